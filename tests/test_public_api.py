"""The built-in plugins keep to the public API: every name that a module of ``agents/`` or ``scenarios/`` imports
from the framework (absolute or relative, at any depth, lazy imports too) is in that framework module's
``__all__`` and listed in the API table of ``docs/architecture.md`` (third-party authors copy the built-ins)."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"


def _framework_imports(path: Path, text: str | None = None) -> list[tuple[int, str, str]]:
    """(line, module, name) for each ``from immunav.framework... import name`` in ``path`` (or ``text``, as if it
    were that file's)."""
    rel = path.relative_to(ROOT).with_suffix("")
    package = ["immunav", *rel.parts[:-1]]
    out = []
    for node in ast.walk(ast.parse(path.read_text() if text is None else text)):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            module = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        if module == "immunav.framework" or module.startswith("immunav.framework."):
            out += [(node.lineno, module, a.name) for a in node.names]
    return out


PLUGIN_FILES = sorted([*(ROOT / "agents").rglob("*.py"), *(ROOT / "scenarios").rglob("*.py")])
IMPORTS = [(p, *imp) for p in PLUGIN_FILES for imp in _framework_imports(p)]


def _documented() -> dict[str, set[str]]:
    """The API table of docs/architecture.md: module -> the names listed for it."""
    section = DOC.read_text().split("## The API the built-in plugins use", 1)[1].split("\n## ", 1)[0]
    table: dict[str, set[str]] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[0].startswith("`immunav.framework"):
            table[cells[0].strip("`")] = set(re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", cells[1]))
    return table


def test_the_plugins_import_something_from_the_framework():
    assert len(PLUGIN_FILES) > 10 and len(IMPORTS) > 50  # the parse finds the imports (a broken walk finds none)
    assert any(m == "immunav.framework.plugins.scenario" and n == "impassable" for _, _, m, n in IMPORTS)


@pytest.mark.parametrize(
    "path, line, module, name", IMPORTS, ids=[f"{p.relative_to(ROOT)}:{ln}:{n}" for p, ln, _, n in IMPORTS]
)
def test_each_framework_name_a_plugin_imports_is_public_and_documented(path, line, module, name):
    public = getattr(importlib.import_module(module), "__all__", ())
    where = f"{path.relative_to(ROOT)}:{line}"
    assert name in public, f"{where} imports {name} from {module}, which is not in that module's __all__"
    if module != "immunav.framework":  # the package's own names are documented with the package
        documented = _documented()
        assert name in documented.get(module, set()), f"{where}: {module}.{name} is missing from {DOC.name}'s API table"


def test_the_parse_resolves_relative_imports_and_sees_private_names():
    text = "from immunav.framework.plugins.scenario import _impassable\nfrom ..framework.sim import geometry\n"
    found = _framework_imports(ROOT / "scenarios" / "probe.py", text)
    assert found == [(1, "immunav.framework.plugins.scenario", "_impassable"), (2, "immunav.framework.sim", "geometry")]
    assert "_impassable" not in importlib.import_module("immunav.framework.plugins.scenario").__all__


def test_the_old_bench_figures_module_is_a_deprecated_alias():
    import sys
    import warnings

    from immunav.framework.batch import plots

    sys.modules.pop("immunav.framework.viz.bench_figures", None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        old = importlib.import_module("immunav.framework.viz.bench_figures")
    assert [w.category for w in caught] == [DeprecationWarning] and "batch.plots" in str(caught[0].message)
    assert all(getattr(old, n) is getattr(plots, n) for n in old.__all__) and set(old.__all__) <= set(plots.__all__)

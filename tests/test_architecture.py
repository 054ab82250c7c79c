"""The layers of docs/architecture.md: no module imports from a layer below it in the table (above it in the
stack), the framework imports no concrete plugin, agents and scenarios never import each other, and no module
takes part in an import circle (counting lazy imports inside functions and ``TYPE_CHECKING`` imports)."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {
    "errors": 1,
    "validation": 1,
    "sim": 1,
    "nav": 2,
    "plugins": 3,
    "runner": 4,
    "batch": 5,
    "analysis": 5,
    "viz": 6,
    "envs": 7,
    "cli": 8,
    "testing": 9,
}


def _imports(path: Path, package: str) -> list[str]:
    """Absolute names of every module ``path`` imports, at any depth (lazy imports too)."""
    tree = ast.parse(path.read_text())
    parts = package.split(".")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = parts[: len(parts) - node.level + 1]
                out.append(".".join(base + ([node.module] if node.module else [])))
            else:
                out.append(node.module or "")
    return out


def _modules(top: str):
    for path in sorted((ROOT / top).rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        yield path, ".".join(("immunav", *rel.parts[:-1]))


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[:2] != ["immunav", "framework"] or len(parts) < 3:
        return None
    return LAYERS.get(parts[2])


@pytest.mark.parametrize(
    "path,package", list(_modules("framework")), ids=lambda v: str(v.relative_to(ROOT)) if isinstance(v, Path) else ""
)
def test_no_framework_module_imports_a_layer_above_its_own(path, package):
    own = _layer(package + ("." + path.stem if path.name != "__init__.py" else ""))
    for name in _imports(path, package):
        assert not name.startswith(("immunav.agents", "immunav.scenarios")), f"{path.name} imports plugin {name}"
        if own is not None:  # inside a layer: never through the package's public face, which imports them all
            assert name != "immunav.framework", f"{path.relative_to(ROOT)} imports immunav.framework itself"
        target = _layer(name)
        if own is not None and target is not None:
            assert target <= own, f"{path.relative_to(ROOT)} (layer {own}) imports {name} (layer {target})"


@pytest.mark.parametrize("top,other", [("agents", "immunav.scenarios"), ("scenarios", "immunav.agents")])
def test_plugin_packages_do_not_import_each_other(top, other):
    for path, package in _modules(top):
        assert not [n for n in _imports(path, package) if n.startswith(other)], path


def test_the_layer_table_of_the_doc_is_complete():
    subpackages = {p.name for p in (ROOT / "framework").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    modules = {p.stem for p in (ROOT / "framework").glob("*.py") if p.stem != "__init__"}
    assert subpackages | modules == set(LAYERS), LAYERS


def test_the_layer_table_of_the_doc_is_the_one_checked():
    doc = (ROOT / "docs" / "architecture.md").read_text()
    drawn = {}
    for line in doc.split("## The framework's layers", 1)[1].split("\n## ", 1)[0].splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) > 2 and cells[0].isdigit():
            for name in cells[1].split(","):
                drawn[name.strip().strip("`").rstrip("/")] = int(cells[0])
    assert drawn == LAYERS


def _all_modules() -> dict[str, Path]:
    """Every module of the three packages by its absolute name (a package by the name of its ``__init__``)."""
    out = {}
    for top in ("framework", "agents", "scenarios"):
        for path, package in _modules(top):
            out[package if path.name == "__init__.py" else f"{package}.{path.stem}"] = path
    return out


def _targets(path: Path, package: str, known: set[str]) -> set[str]:
    """The modules of ``known`` that ``path`` imports, at any depth: ``from a import b`` is module ``a.b`` when
    there is one, else ``a`` itself."""
    parts = package.split(".")
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
    return out & known


def import_graph(modules: dict[str, Path]) -> nx.DiGraph:
    known = set(modules)
    graph = nx.DiGraph()
    graph.add_nodes_from(known)
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        graph.add_edges_from((name, t) for t in _targets(path, package, known) if t != name)
    return graph


def import_circles(graph: nx.DiGraph) -> list[list[str]]:
    """One circle through each group of modules that import one another, shortest first."""
    return sorted(
        (nx.find_cycle(graph.subgraph(group)) for group in nx.strongly_connected_components(graph) if len(group) > 1),
        key=len,
    )


def test_no_module_takes_part_in_an_import_circle():
    circles = import_circles(import_graph(_all_modules()))
    shown = ["  " + " -> ".join([a for a, _ in c] + [c[0][0]]) for c in circles]
    assert not circles, "import circles (lazy and TYPE_CHECKING imports count):\n" + "\n".join(shown)


def test_the_circle_check_sees_a_lazy_import(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("from . import b\n")
    b.write_text("def f():\n    from .a import g\n")
    circles = import_circles(import_graph({"p.a": a, "p.b": b}))
    assert [sorted(x for x, _ in c) for c in circles] == [["p.a", "p.b"]]

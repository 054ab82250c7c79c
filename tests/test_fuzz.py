"""Property-based fuzzing (hypothesis) of every registered command and every loader: whatever is typed or
read gives a result or one clear line, with a documented exit code, no traceback and no hang.

Parametrised over what is registered (``immunav.framework.cli.commands()``, the plugin registries), so a command
or plugin added later is fuzzed by being registered. The examples are derandomised (the same every run) and few
per case, so the whole file takes well under a minute; ``benchmarks/fuzz.py`` runs thousands at random.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from immunav.agents.idiotypic.mappings import default_mapping
from immunav.framework.cli import commands
from immunav.framework.testing.fuzz_loaders import check, loaders
from immunav.framework.testing.fuzzing import Harness
from immunav.framework.testing.strategies import argv_strategy

CLI_EXAMPLES = 40  # per command
LOADER_EXAMPLES = 8  # per loader (there are ~35)
FUZZ = settings(
    max_examples=CLI_EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
SEEDS = [default_mapping("primitive").to_dict(), default_mapping("assisted").to_dict()]


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    h = Harness(tmp_path_factory.mktemp("fuzz"), timeout_s=30.0)
    for i, doc in enumerate(SEEDS):
        h.add_file("json", f"mapping-{i}.json", json.dumps(doc).encode())
    h.results = Path(h.make_results_db(["--arbiters", "random,subsumption", "--seeds", "2", "--motion", "kinematic"]))
    h.make_trace(["--arbiter", "idiotypic", "--motion", "kinematic", "--time-limit", "5"])
    return h


@pytest.mark.parametrize("command", list(commands()))
def test_every_command_line_gives_a_result_or_one_line_exit_2(harness, command):
    seen: list[str] = []

    @FUZZ
    @given(argv_strategy(harness, command))
    def one(argv):
        inv = harness.invoke(argv)
        seen.append(inv.outcome)
        assert inv.acceptable, inv.describe()
        if inv.outcome == "usage":  # one line that says what is wrong, never a usage dump
            lines = [ln for ln in inv.err.splitlines() if ln.strip() and not ln.startswith(("WARNING", "INFO"))]
            assert len(lines) == 1 and lines[0].startswith("immunav") and "error: " in lines[0], inv.describe()

    one()
    assert seen, "hypothesis ran no example"
    assert "ok" in seen or "capped" in seen or command == "plugins", seen  # some command lines ran


@pytest.mark.parametrize("name", list(loaders(SEEDS)))
def test_every_loader_loads_or_refuses_with_an_input_error(harness, tmp_path, name):
    loader = loaders(SEEDS, [harness.results.read_bytes()])[name]

    @settings(FUZZ, max_examples=LOADER_EXAMPLES)
    @given(loader.strategy)
    def one(value):
        result = check(loader, value, tmp_path)
        assert result in ("ok", "refused"), f"{name}: {result} for {value!r:.300}"

    one()


@pytest.mark.parametrize(
    "argv, code, needle",
    [
        (["bench", "--seed-start", "9223372036854775807", "--seeds", "2"], 2, "beyond the largest seed"),
        (["bench", "--replay", "18446744073709551616"], 2, "--replay"),
        (["bench", "--seeds", "1000000000000"], 2, "--seeds"),
        (["bench", "--arbiters", "idiotypic:substeps=1000000000"], 2, "substeps must be between 1 and 1000"),
        (["bench", "--scenarios", "cluttered:obstacles=100000"], 2, "obstacles must be between 0 and 100"),
        (["run", "--arbiter-opt", "hold_s=nan"], 2, "hold_s"),
        (["run", "--laser-noise", "inf"], 2, "--laser-noise: must be a finite number"),
        (["graph", "--top", "-5"], 2, "--top"),
        (
            ["run", "--scenario-opt", "width=nan"],
            2,
            "option width='nan' for scenario one-door-v0 must be a finite number",
        ),
        (["bench", "--backend", "ray", "--ray-address", "127.0.0.1:1"], 2, "cannot reach Ray at '127.0.0.1:1'"),
    ],
)
def test_the_inputs_of_the_report_are_one_line_and_exit_2(harness, argv, code, needle):
    inv = harness.invoke(argv)
    assert inv.code == code and needle in inv.err and "Traceback" not in inv.err, inv.describe()

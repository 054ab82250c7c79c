"""Fuzz every registered ``immunav`` command and every loader with thousands of random inputs and count how each
ended: the figures behind "no traceback and no hang for any input" (docs/batch.md, "Errors").

    python benchmarks/fuzz.py [--examples 5000] [--seed 0] [--json]

Command lines come from :func:`immunav.framework.testing.strategies.argv_strategy` (each command's own options, values
near their bounds, registered plugins and their options, broken files, junk) and run in this process under
bounded work (:class:`~immunav.framework.testing.fuzzing.Harness`: short simulations, batches in-process); loader
inputs from :func:`immunav.framework.testing.fuzz_loaders.loaders` (plugin options as text and as values, mapping
files, recorded settings, results files). About 70 % of the examples go to the commands. Every input must end
in a result or one clear error: a traceback, a hang (more than ``--timeout`` s), an exit code other than 0, 2,
or 1 for a plugin's own error or failed runs, or a loader raising anything but an input error, is counted as
wrong and listed.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

BAD = ("traceback", "hang", "internal", "wrong-code", "crash")


def run(
    examples: int = 5000,
    seed: int = 0,
    timeout_s: float = 20.0,
    cli_share: float = 0.7,
    *,
    files: bool = True,
    only_files: bool = False,
) -> dict[str, Any]:
    """Fuzz until ``examples`` inputs were tried; returns the counts and the first wrong ones. ``files``: also
    the files from elsewhere of :mod:`fuzz_files` (file kinds, alias bombs, big numbers, damaged rows, crafted
    checkpoints and policies); ``only_files``: those alone (no command lines, no other loaders)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    from immunav.agents.idiotypic.mappings import default_mapping
    from immunav.framework.cli import commands
    from immunav.framework.testing.fuzz_loaders import check, loaders
    from immunav.framework.testing.fuzzing import Harness
    from immunav.framework.testing.strategies import argv_strategy

    seeds = [default_mapping("primitive").to_dict(), default_mapping("assisted").to_dict()]
    folder = Path(tempfile.mkdtemp(prefix="immunav-fuzz-"))
    harness = Harness(folder / "cli", timeout_s=timeout_s)
    for i, doc in enumerate(seeds):
        harness.add_file("json", f"mapping-{i}.json", json.dumps(doc).encode())
    results = harness.make_results_db(["--arbiters", "random,subsumption", "--seeds", "2", "--motion", "kinematic"])
    harness.make_trace(["--arbiter", "idiotypic", "--motion", "kinematic", "--time-limit", "5"])
    (folder / "loaders").mkdir()
    cmds = [] if only_files else list(commands())
    lds = loaders(seeds, [Path(results).read_bytes()])
    if files:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from fuzz_files import file_loaders

        extra = file_loaders(Path(results).read_bytes())
        lds = extra if only_files else {**lds, **extra}
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    wrong: list[str] = []
    seconds: collections.Counter = collections.Counter()
    growth: dict[str, Any] = {"mb": 0.0, "target": None}  # the most RSS one input added above what was held before
    total = 0
    rounds = 0
    t0 = time.perf_counter()

    def fuzz(name: str, strategy: Any, n: int, one: Any) -> None:
        nonlocal total

        @hseed(seed * 1000 + rounds)
        @settings(
            max_examples=n,
            deadline=None,
            database=None,
            phases=[Phase.generate],
            suppress_health_check=list(HealthCheck),
        )
        @given(strategy)
        def body(value: Any) -> None:
            nonlocal total
            t = time.perf_counter()
            before = _reset_peak_rss()
            outcome, detail = one(value)
            grown = _peak_rss_now() - before
            if grown > growth["mb"]:
                growth.update(mb=grown, target=name)
            seconds[name] += time.perf_counter() - t
            counts[name][outcome] += 1
            total += 1
            if outcome in BAD and len(wrong) < 50:
                wrong.append(f"{name}: {detail}")

        body()

    while total < examples:
        left = examples - total
        per_cmd = max(1, round(left * cli_share / len(cmds))) if cmds else 0
        if not cmds:
            cli_share = 0.0
        per_loader = max(1, round(left * (1 - cli_share) / len(lds)))
        for cmd in cmds:

            def one_cli(argv: list[str]) -> tuple[str, str]:
                inv = harness.invoke(argv)
                return inv.outcome, inv.describe()

            fuzz(f"immunav {cmd}", argv_strategy(harness, cmd), per_cmd, one_cli)
        for name, loader in lds.items():

            def one_loader(value: Any, loader: Any = loader) -> tuple[str, str]:
                result = check(loader, value, folder / "loaders", timeout_s)
                return result.split(":")[0], f"{result} for {value!r:.300}"

            fuzz(name, loader.strategy, per_loader, one_loader)
        rounds += 1
    overall: collections.Counter = collections.Counter()
    for c in counts.values():
        overall.update(c)
    return {
        "examples": total,
        "seed": seed,
        "seconds": round(time.perf_counter() - t0, 1),
        "tracebacks": overall["traceback"],
        "hangs": overall["hang"],
        "wrong_exit_codes": overall["internal"] + overall["wrong-code"],
        "loader_crashes": overall["crash"],
        "markers": sum("MARKER" in w for w in wrong),
        # every input runs in this process (cli.main under work limits): the process's peak holds every library
        # any input imported (torch, matplotlib, PyBullet, ...) at once; what one input adds is the growth
        "peak_rss_mb": round(_peak_rss_mb(), 1),
        "max_input_rss_growth_mb": round(growth["mb"], 1),
        "max_input_rss_growth_target": growth["target"],
        "rss_target_mb": RSS_TARGET_MB,
        "outcomes": dict(overall),
        "by_target": {k: dict(v) for k, v in sorted(counts.items())},
        "seconds_by_target": {k: round(v, 1) for k, v in sorted(seconds.items())},
        "wrong": wrong,
    }


RSS_TARGET_MB = 500.0


def _peak_rss_mb() -> float:
    """The largest resident set this process, or any child it waited for, has had (Linux: ru_maxrss in KiB)."""
    import resource

    return max(resource.getrusage(w).ru_maxrss for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)) / 1024


def _status_mb(field: str) -> float:
    try:
        with open("/proc/self/status") as fh:
            return next(int(ln.split()[1]) for ln in fh if ln.startswith(field + ":")) / 1024
    except (OSError, StopIteration, ValueError):  # not Linux
        return 0.0


def _reset_peak_rss() -> float:
    """Reset the kernel's high-water mark of this process's RSS (Linux ``clear_refs``); returns the RSS now."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    return _status_mb("VmRSS")


def _peak_rss_now() -> float:
    return _status_mb("VmHWM")


def _table(res: dict[str, Any]) -> str:
    from immunav.framework.batch.summary import markdown_table

    kinds = ["ok", "capped", "usage", "plugin", "failed-runs", "refused", *BAD]
    kinds = [k for k in kinds if any(k in v for v in res["by_target"].values())]
    body = [
        [name, str(sum(c.values())), *[str(c.get(k, 0)) for k in kinds], f"{res['seconds_by_target'][name]:.1f}"]
        for name, c in res["by_target"].items()
    ]
    return markdown_table(["target", "inputs", *kinds, "s"], body)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=5000, help="inputs to try in all (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="hypothesis's seed (default: %(default)s)")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds before an input counts as a hang")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument(
        "--only-files", action="store_true", help="only the files from elsewhere (benchmarks/fuzz_files.py)"
    )
    ap.add_argument("--no-files", action="store_true", help="without the files from elsewhere")
    a = ap.parse_args(argv)
    res = run(a.examples, a.seed, a.timeout, files=not a.no_files, only_files=a.only_files)
    if a.json:
        print(json.dumps(res))
    else:
        print(_table(res))
        print(
            f"\n{res['examples']} inputs in {res['seconds']} s (seed {res['seed']}): {res['tracebacks']} tracebacks, "
            f"{res['hangs']} hangs, {res['wrong_exit_codes']} wrong exit codes, {res['loader_crashes']} loader crashes, "
            f"{res['markers']} markers; the most RSS one input added: {res['max_input_rss_growth_mb']:.0f} MB "
            f"({res['max_input_rss_growth_target']}; target <= {res['rss_target_mb']:.0f} MB), the process's peak "
            f"with every library any input loaded: {res['peak_rss_mb']:.0f} MB"
        )
        for w in res["wrong"]:
            print("WRONG", w)
    bad = any(res[k] for k in ("tracebacks", "hangs", "wrong_exit_codes", "loader_crashes", "markers"))
    return 1 if bad or res["max_input_rss_growth_mb"] > res["rss_target_mb"] else 0


if __name__ == "__main__":
    sys.exit(main())

"""Every output of run, bench, report, plot and graph is checked writable before any work: a path in a missing
folder, a device such as /dev/full, a place where no file can be made (/proc), a folder given as a file, a
file given as a folder and a FIFO that nobody reads are refused at once, exit 2, in one line naming the option
and the path. "At once" is checked by running under a cap of zero runs: a simulation started would raise
``LimitReached`` instead of the error."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from immunav.framework.cli import main
from immunav.framework.errors import EXIT_CODES, InputError
from immunav.framework.runner.limits import LimitReached, WorkLimits
from immunav.framework.validation import check_writable

NO_RUNS = WorkLimits(runs=0, in_process=True)
FAST = ["--motion", "kinematic", "--time-limit", "5"]
HAS_FULL = Path("/dev/full").exists()


def _bad(tmp_path: Path, kind: str, suffix: str) -> Path:
    """A path of ``kind`` that cannot be written."""
    if kind == "missing-folder":
        return tmp_path / "no" / f"out{suffix}"
    if kind == "dev-full":
        if not HAS_FULL:
            pytest.skip("needs /dev/full")
        path = tmp_path / f"full{suffix}"
        path.symlink_to("/dev/full")
        return path
    if kind == "proc":  # a place where not even root can make a file
        return Path("/proc") / f"immunav-test{suffix}"
    if kind == "folder":
        path = tmp_path / f"dir{suffix}"
        path.mkdir()
        return path
    if kind == "fifo":
        path = tmp_path / f"fifo{suffix}"
        os.mkfifo(path)
        return path
    raise AssertionError(kind)


def _refused(argv: list[str], path: Path, option: str, capsys) -> None:
    assert main(argv, limits=NO_RUNS) == EXIT_CODES[InputError] == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and repr(str(path)) in err and option in err, err
    assert cap.out == ""


RUN = ["run", "--arbiter", "random", "--seed", "0", *FAST]


@pytest.mark.parametrize("kind", ["missing-folder", "dev-full", "proc", "folder", "fifo"])
def test_run_trace(tmp_path, capsys, kind):
    path = _bad(tmp_path, kind, ".jsonl")
    _refused([*RUN, "--trace", str(path)], path, "--trace file", capsys)


@pytest.mark.parametrize("kind", ["dev-full", "proc", "folder", "file-as-folder"])
def test_run_record(tmp_path, capsys, kind):
    if kind == "file-as-folder":
        (tmp_path / "f").write_text("")
        path = tmp_path / "f" / "v.gif"
    else:
        path = _bad(tmp_path, kind, ".gif")
    _refused([*RUN, "--record", str(path)], path, "--record file", capsys)


@pytest.mark.parametrize("kind", ["proc", "a-file"])
def test_run_plots(tmp_path, capsys, kind):
    path = Path("/proc/immunav-test/plots") if kind == "proc" else tmp_path / "plots"
    if kind == "a-file":
        path.write_text("")
    _refused([*RUN, "--plots", str(path)], path, "--plots folder", capsys)


@pytest.mark.parametrize(
    ("option", "kind", "suffix"),
    [
        ("--csv", "missing-folder", ".csv"),
        ("--csv", "dev-full", ".csv"),
        ("--plots", "proc", ""),
        ("--db", "missing-folder", ".sqlite"),
        ("--db", "proc", ".sqlite"),
    ],
)
def test_bench_outputs(tmp_path, capsys, option, kind, suffix):
    path = _bad(tmp_path, kind, suffix)
    db = [] if option == "--db" else ["--db", str(tmp_path / "r.sqlite")]
    argv = ["bench", "--arbiters", "random", "--seeds", "1", *FAST, "--no-progress", *db, option, str(path)]
    _refused(argv, path, f"{option} {'folder' if option == '--plots' else 'file'}", capsys)
    assert not (tmp_path / "r.sqlite").exists()  # nothing was created either


def test_bench_summary_only_csv_and_its_pairwise_file(tmp_path, capsys):
    csv = tmp_path / "s.csv"
    (tmp_path / "s_pairwise.csv").mkdir()  # the second file bench writes beside --csv
    _refused(["bench", "--summary-only", "--db", str(tmp_path / "r.sqlite"), "--csv", str(csv)],
             tmp_path / "s_pairwise.csv", "--csv pairwise file", capsys)  # fmt: skip


@pytest.mark.parametrize("kind", ["missing-folder", "dev-full", "proc"])
def test_report_out_before_the_database_is_read(tmp_path, capsys, kind):
    path = _bad(tmp_path, kind, ".html")
    _refused(["report", str(tmp_path / "none.sqlite"), "-o", str(path)], path, "--out file", capsys)


@pytest.mark.parametrize("kind", ["proc", "a-file"])
def test_plot_out_before_the_trace_is_read(tmp_path, capsys, kind):
    path = Path("/proc/immunav-test") if kind == "proc" else tmp_path / "plots"
    if kind == "a-file":
        path.write_text("")
    _refused(["plot", str(tmp_path / "none.jsonl"), "-o", str(path)], path, "--out folder", capsys)


@pytest.mark.parametrize("kind", ["missing-folder", "dev-full", "proc"])
def test_graph_out(tmp_path, capsys, kind):
    path = _bad(tmp_path, kind, ".graphml")
    _refused(["graph", "--out", str(path)], path, "--out file", capsys)


@pytest.mark.parametrize("method,suffix", [("cma", ".json"), ("ppo", ".npz")])
@pytest.mark.parametrize("kind", ["missing-folder", "dev-full", "proc", "folder"])
def test_train_out_before_any_training(tmp_path, capsys, kind, method, suffix):
    path = _bad(tmp_path, kind, suffix)
    assert main(["train", "--method", method, "--out", str(path), "--holdout-seeds", "0"], limits=NO_RUNS) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and str(path) in err, err


def test_what_can_be_written_passes_the_check_and_the_run_starts(tmp_path):
    null = tmp_path / "null.jsonl"
    null.symlink_to(os.devnull)  # written directly, as a pipe or a terminal would be
    for argv in (
        [*RUN, "--trace", str(null)],
        [*RUN, "--trace", str(tmp_path / "t.jsonl"), "--plots", str(tmp_path / "p" / "plots")],
        [*RUN, "--record", str(tmp_path / "v" / "deeper" / "v.gif")],  # the recorder makes its folders
    ):
        with pytest.raises(LimitReached):  # got past every check to the first run
            main(argv, limits=NO_RUNS)
    assert not (tmp_path / "p").exists()  # the check made no folder (the plots are written after the runs)
    assert not [p for p in tmp_path.rglob("*") if p.name.startswith(".immunav-check-")]  # and left no probe file


def test_check_writable_directly(tmp_path):
    check_writable(tmp_path / "a.csv", "x")
    check_writable(tmp_path / "a" / "b", "x", folder=True)
    check_writable(tmp_path / "a" / "b.gif", "x", makes_folders=True)
    with pytest.raises(InputError, match=r"folder .* does not exist"):
        check_writable(tmp_path / "a" / "b.csv", "x")
    with pytest.raises(InputError, match="NUL"):
        check_writable(str(tmp_path / "a") + "\0b", "x")
    assert list(tmp_path.iterdir()) == []

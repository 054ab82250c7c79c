"""``immunav report``: one self-contained HTML page of a results database (``immunav bench --db``).

    immunav report results.sqlite -o report.html [--history trained.json ...] [--title TEXT]

The page (:mod:`immunav.framework.viz.report`) has the summary table with intervals and tests, the
distributions per arbiter and scenario, each seed's run, learning curves for runs of cycles, training
histories, and every failed or collided run with the command that replays it. No server, no network: open it
in any browser.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..validation import check_writable
from . import Command, UsageError

__all__ = ["COMMAND"]


def _configure(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("db", type=Path, help="a results database written by immunav bench")
    ap.add_argument(
        "-o", "--out", type=Path, default=Path("report.html"), metavar="FILE", help="the page (default: report.html)"
    )
    ap.add_argument(
        "--history",
        type=Path,
        action="append",
        default=[],
        metavar="FILE",
        help="a mapping file written by immunav train, whose fitness history to plot (repeatable; mapping files "
        "named by the rows' arbiter options are found on their own)",
    )
    ap.add_argument("--title", default=None, help="the page's title (default: the database's name)")
    ap.add_argument("--json", action="store_true", help="print what was written as one JSON object")


def _report(a: argparse.Namespace) -> int:
    from ..batch import ResultStore
    from ..viz.report import write_report

    if a.out.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--out must end in .html, got {a.out.name!r}")
    check_writable(a.out, "--out file")  # before the database is read
    for h in a.history:
        if not h.is_file():
            raise UsageError(f"--history file {str(h)!r} does not exist")
    with ResultStore(a.db, readonly=True) as store:
        rows = store.rows()
    if not rows:
        raise UsageError(f"results database {str(a.db)!r} holds no runs")
    try:
        path = write_report(rows, a.out, db=str(a.db), histories=a.history, title=a.title)
    except OSError as exc:
        raise UsageError(f"cannot write {str(a.out)!r}: {exc.strerror}") from None
    if a.json:
        print(json.dumps({"report": str(path), "runs": len(rows), "bytes": path.stat().st_size}))
    else:
        print(f"wrote {path} ({len(rows)} runs, {path.stat().st_size / 1e6:.1f} MB)", file=sys.stderr)
    return 0


COMMAND = Command("report", "write a self-contained HTML report of a results database", _configure, _report)

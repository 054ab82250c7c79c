"""The ``--trace FILE`` of ``immunav run``: every decision written as JSON lines or CSV, atomically."""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import shlex
import tempfile
from pathlib import Path
from typing import IO, Any

from ..batch.sim_json import sim_config_to_dict
from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from . import UsageError

__all__ = ["TraceWriter", "trace_header"]


class TraceWriter:
    """Writes decision records as JSON lines (after a header line saying what ran) or CSV (columns fixed by the
    first record) to a temporary file beside ``path``, renamed to ``path`` by :meth:`commit`: a failed write
    leaves no half-written trace, and :meth:`flush` (after each run, before its result is printed) surfaces a
    full disk as one line, exit 2."""

    def __init__(self, path: Path, header: dict[str, Any]) -> None:
        if path.suffix not in (".csv", ".jsonl"):
            raise UsageError(f"--trace file must end in .csv or .jsonl, got {path.name!r}")
        if path.is_dir():
            raise UsageError(f"cannot write trace file {str(path)!r}: it is a folder")
        self.path = path
        self._tmp: str | None = None
        try:
            if path.exists() and not path.is_file():  # /dev/stdout, a FIFO: written directly
                self._fh: IO[str] = path.open("w", newline="")
            else:
                fd, self._tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent) or ".")
                self._fh = os.fdopen(fd, "w", newline="")
        except (OSError, ValueError) as exc:
            raise UsageError(
                f"cannot write trace file {str(path)!r}: {getattr(exc, 'strerror', None) or exc}"
            ) from None
        self._csv = path.suffix == ".csv"
        self._writer: csv.DictWriter | None = None
        if not self._csv:
            self._fh.write(json.dumps(header) + "\n")

    def __call__(self, rec: dict[str, Any]) -> None:
        try:
            if not self._csv:
                self._fh.write(json.dumps(rec) + "\n")
                return
            flat = {k: (";".join(map(str, v)) if isinstance(v, (list, tuple)) else v) for k, v in rec.items()}
            if self._writer is None:
                self._writer = csv.DictWriter(self._fh, fieldnames=list(flat), extrasaction="ignore")
                self._writer.writeheader()
            self._writer.writerow(flat)
        except OSError as exc:
            self._fail(exc)

    def flush(self) -> None:
        try:
            self._fh.flush()
        except OSError as exc:
            self._fail(exc)

    def commit(self) -> None:
        """Flush, sync and rename the trace into place."""
        try:
            self._fh.flush()
            if self._tmp is not None:
                os.fsync(self._fh.fileno())
            self._fh.close()
            if self._tmp is not None:
                os.chmod(self._tmp, 0o666 & ~_umask())
                os.replace(self._tmp, self.path)
                self._tmp = None
        except OSError as exc:
            self._fail(exc)

    def discard(self) -> None:
        """Close and remove the temporary file (after a failure); safe to call twice."""
        with contextlib.suppress(OSError):
            self._fh.close()
        if self._tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._tmp)
            self._tmp = None

    def _fail(self, exc: OSError) -> None:
        self.discard()
        raise UsageError(f"cannot write trace file {str(self.path)!r}: {exc.strerror or exc}; nothing was written")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def trace_header(a: argparse.Namespace, cfg: Any, **extra: Any) -> dict[str, Any]:
    """What a trace's first line records: enough to rebuild the room and the arbiter (``immunav plot``), and
    ``extra`` (a team's specs)."""
    from ..viz.plots import TRACE_FORMAT

    return {
        "immunav_trace": TRACE_FORMAT,
        "command": "immunav " + shlex.join(getattr(a, "argv", ["run"])),
        "scenario": scenarios().resolve(a.scenario),
        "scenario_options": parse_options(a.scenario_opt),
        "arbiter": arbiters().resolve(a.arbiter),
        "arbiter_options": parse_options(a.arbiter_opt),
        "sim": sim_config_to_dict(cfg),
        **extra,
    }

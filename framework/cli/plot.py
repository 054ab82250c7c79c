"""``immunav plot``: figures of a decision trace (``immunav run --trace FILE``), headless.

    immunav plot trace.jsonl -o figs/ [--seed S] [--scenario ID --scenario-opt K=V] [--arbiter ID --arbiter-opt K=V]

Writes ``trajectory.png`` (the room, the start, the path coloured by the behaviour running, collisions),
``timeline.png`` (antigens present, antibody concentrations with each decision's winner, the behaviour chosen)
and, for an arbiter with an antibody network, ``network.png`` (:mod:`immunav.framework.viz.plots`). A JSON-lines
trace names its scenario and arbiter in its first line; a CSV trace does not, so give ``--scenario`` (and
``--arbiter`` for the network) for one; either option overrides the header.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..nav.behaviours import BEHAVIOUR_SETS
from ..plugins.arbiter import ArbiterContext
from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from ..validation import check_writable
from . import Command, UsageError
from .options import seed_number

__all__ = ["COMMAND"]


def _configure(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("trace", type=Path, help="a trace written by immunav run --trace (.jsonl or .csv)")
    ap.add_argument("-o", "--out", type=Path, default=Path("plots"), metavar="DIR", help="folder (default: plots)")
    ap.add_argument(
        "--seed", type=seed_number, action="append", default=None, metavar="S", help="only seed S (repeatable)"
    )
    ap.add_argument("--scenario", default=None, help="scenario id (default: the trace header's)")
    ap.add_argument("--scenario-opt", action="append", default=None, metavar="KEY=VALUE", help="scenario option")
    ap.add_argument("--arbiter", default=None, help="arbiter id, for the network (default: the trace header's)")
    ap.add_argument("--arbiter-opt", action="append", default=None, metavar="KEY=VALUE", help="arbiter option")
    ap.add_argument("--json", action="store_true", help="print the files written as one JSON object")


def _network(arbiter: str | None, options: dict[str, Any], behaviour_set: str) -> Any:
    """The network of ``arbiter`` as configured (what it starts from), or None for one without a network."""
    if arbiter is None:
        return None
    arb = arbiters().create(arbiter, options)
    arb.setup(ArbiterContext(behaviour_set))
    if not callable(getattr(arb, "interaction_graph", None)):
        return None
    G = arb.interaction_graph()
    G.graph["title"] = f"{arbiter}'s network as configured (before any learning in the run)"
    return G


def _plot(a: argparse.Namespace) -> int:
    from ..viz.plots import arena_for, read_trace, write_trace_plots

    check_writable(a.out, "--out folder", folder=True)  # before the trace is read
    tr = read_trace(a.trace)
    head = tr.header or {}
    scen_id = a.scenario or head.get("scenario")
    if scen_id is None:
        raise UsageError(f"{a.trace.name} does not say its scenario (a CSV trace): give --scenario")
    scen_opts = parse_options(a.scenario_opt) if a.scenario_opt is not None else head.get("scenario_options", {})
    arb_id = a.arbiter or head.get("arbiter")
    arb_opts = parse_options(a.arbiter_opt) if a.arbiter_opt is not None else head.get("arbiter_options", {})
    scen = scenarios().create(scen_id, scen_opts)
    records = tr.records
    if a.seed:
        records = [r for r in records if int(r.get("seed", 0)) in set(a.seed)]
        if not records:
            raise UsageError(f"{a.trace.name} has no decisions of seed(s) {a.seed}; it has {tr.seeds()}")
    behaviour_set = head.get("sim", {}).get("behaviour_set", "primitive")
    if behaviour_set not in BEHAVIOUR_SETS:
        behaviour_set = "primitive"
    G = _network(arb_id, arb_opts, behaviour_set)
    label = f"{(arb_id or '?').removesuffix('-v0')} in {scen_id}"
    try:
        files = write_trace_plots(records, a.out, lambda seed: arena_for(scen, seed), graphs=lambda s: G, label=label)
    except OSError as exc:
        raise UsageError(f"cannot write to {str(a.out)!r}: {exc.strerror}") from None
    if a.json:
        print(json.dumps({"trace": str(a.trace), "files": [str(f) for f in files]}))
    else:
        for f in files:
            print(f"wrote {f}", file=sys.stderr)
    return 0


COMMAND = Command("plot", "draw a trace's trajectory, antigen/concentration timeline and network", _configure, _plot)

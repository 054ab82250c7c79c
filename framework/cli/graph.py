"""``immunav graph``: analyse an arbiter's antibody network and write it as GraphML or GEXF.

    immunav graph [--arbiter idiotypic] [--mapping FILE] [--out network.graphml] [--json] [--top N]

The network comes from the arbiter (through the registry: the framework imports no arbiter), which must offer
``interaction_graph()``; ``--mapping FILE`` is short for ``--arbiter-opt mapping=FILE`` (a saved mapping).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..analysis.graph import analyse, export_graph, format_analysis
from ..nav.behaviours import BEHAVIOUR_SETS
from ..plugins.arbiter import ArbiterContext
from ..plugins.config import parse_options
from ..plugins.registry import arbiters
from ..validation import check_writable
from . import Command, UsageError
from .options import file_path, int_option

__all__ = ["COMMAND"]


def _configure(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--arbiter", default="idiotypic", help="arbiter id (default: %(default)s)")
    ap.add_argument(
        "--arbiter-opt", action="append", metavar="KEY=VALUE", default=[], help="set an arbiter option (repeatable)"
    )
    ap.add_argument("--mapping", type=Path, metavar="FILE", help="a saved mapping (JSON) instead of the default")
    ap.add_argument(
        "--behaviours",
        choices=BEHAVIOUR_SETS,
        default=None,
        help="the behaviour set whose hand-designed mapping is the default (default: the set a --mapping "
        "file names, else primitive)",
    )
    ap.add_argument(
        "--out",
        type=file_path,
        metavar="FILE",
        default=Path("network.graphml"),
        help="write the graph here, .graphml or .gexf (default: %(default)s)",
    )
    ap.add_argument(
        "--top",
        type=int_option(0, 1000),
        default=5,
        metavar="N",
        help="strongest edges to list, 0 .. 1000 (default: 5)",
    )
    ap.add_argument("--json", action="store_true", help="print the analysis as JSON")


def _graph(a: argparse.Namespace) -> int:
    if a.out.suffix not in (".graphml", ".gexf"):
        raise UsageError(f"--out must end in .graphml or .gexf, got {a.out.name!r}")
    check_writable(a.out, "--out file")
    opts = parse_options(a.arbiter_opt)
    if a.mapping is not None:
        opts["mapping"] = str(a.mapping)
    arb = arbiters().create(a.arbiter, opts)
    named = getattr(getattr(arb, "mapping", None), "behaviours", None) if a.mapping is not None else None
    arb.setup(ArbiterContext(a.behaviours or named or "primitive"))
    if not callable(getattr(arb, "interaction_graph", None)):
        raise UsageError(f"arbiter {a.arbiter!r} has no antibody network (no interaction_graph())")
    G = arb.interaction_graph()
    result = analyse(G, a.top)
    export_graph(G, a.out)  # whole or not at all; a failure is one line, exit 2
    if a.json:
        print(json.dumps({"file": str(a.out), **result}))
    else:
        print(format_analysis(result))
        print(f"wrote {a.out}")
    return 0


COMMAND = Command(
    "graph", "analyse an arbiter's antibody stimulation/suppression graph and export it", _configure, _graph
)

"""An immune network as a signed, weighted :class:`networkx.DiGraph`, its analysis, and GraphML/GEXF export.

Framework code: it takes matrices and labels, never an arbiter. Nodes are antibodies (``kind="antibody"``) and
antigens (``kind="antigen"``). An edge ``u -> v`` means *u acts on v*, with ``weight`` the net signed effect
(> 0 stimulation, < 0 suppression) and ``sign``/``kind`` saying which:

- antigen p -> antibody i: ``weight = paratope[i, p]`` (paper eq. 2's antigen term);
- antibody j -> antibody i, from the idiotope matrix (``idiotope[j, i]``: i's paratope recognises j's idiotope):
  i is stimulated by j (``+idiotope[j, i]``) and suppressed by j when j recognises i (``-k1 * idiotope[i, j]``);
  the edge holds both parts (``stimulation``, ``suppression``) and their sum as ``weight``. Zero edges are left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..validation import atomic_write

if TYPE_CHECKING:
    import networkx as nx

__all__ = [
    "build_graph",
    "strongest",
    "strengths",
    "cycles",
    "components",
    "centrality",
    "analyse",
    "export_graph",
    "format_analysis",
]


def build_graph(
    paratope: np.ndarray, idiotope: np.ndarray, antibodies: Sequence[str], antigens: Sequence[str], k1: float = 1.0
) -> nx.DiGraph:
    """The network of paratope (N × L) and idiotope (N × N) affinities, ``k1`` weighing suppression."""
    import networkx as nx

    P, M = np.asarray(paratope, dtype=float), np.asarray(idiotope, dtype=float)
    n, L = len(antibodies), len(antigens)
    if P.shape != (n, L) or M.shape != (n, n):
        raise ValueError(f"expected paratope {n}x{L} and idiotope {n}x{n}, got {P.shape} and {M.shape}")
    G = nx.DiGraph(k1=float(k1))
    for name in antigens:
        G.add_node(name, kind="antigen")
    for name in antibodies:
        G.add_node(name, kind="antibody")
    for i, ab in enumerate(antibodies):
        for p, ag in enumerate(antigens):
            w = float(P[i, p])
            if w:
                G.add_edge(
                    ag,
                    ab,
                    weight=w,
                    stimulation=max(w, 0.0),
                    suppression=min(w, 0.0),
                    sign=1 if w > 0 else -1,
                    kind="paratope",
                )
    for j, src in enumerate(antibodies):
        for i, dst in enumerate(antibodies):
            if i == j:
                continue  # self-recognition cancels out of eq. 2 when k1 = 1 and is not an interaction
            stim, sup = float(M[j, i]), -float(k1) * float(M[i, j])
            if stim or sup:
                w = stim + sup
                G.add_edge(
                    src,
                    dst,
                    weight=w,
                    stimulation=stim,
                    suppression=sup,
                    sign=1 if w > 0 else (-1 if w < 0 else 0),
                    kind="idiotope",
                )
    return G


def strongest(G: nx.DiGraph, n: int = 5, kind: str | None = None) -> dict[str, list[tuple[str, str, float]]]:
    """The ``n`` strongest stimulating and suppressing edges (u, v, weight), optionally of one ``kind``."""
    edges = [(u, v, d["weight"]) for u, v, d in G.edges(data=True) if kind is None or d["kind"] == kind]
    stim = sorted((e for e in edges if e[2] > 0), key=lambda e: -e[2])[:n]
    sup = sorted((e for e in edges if e[2] < 0), key=lambda e: e[2])[:n]
    return {"stimulators": stim, "suppressors": sup}


def strengths(G: nx.DiGraph) -> dict[str, dict[str, float]]:
    """Per node: summed positive and negative weight in and out (``in_stim``, ``in_sup``, ``out_stim``, ...)."""
    out: dict[str, dict[str, float]] = {}
    for node in G.nodes:
        ins = [d["weight"] for _, _, d in G.in_edges(node, data=True)]
        outs = [d["weight"] for _, _, d in G.out_edges(node, data=True)]
        out[node] = {
            "in_stim": sum(w for w in ins if w > 0),
            "in_sup": sum(w for w in ins if w < 0),
            "out_stim": sum(w for w in outs if w > 0),
            "out_sup": sum(w for w in outs if w < 0),
        }
    return out


def cycles(G: nx.DiGraph, max_length: int = 4) -> list[list[str]]:
    """Simple cycles among antibodies (antigens have no in-edges), up to ``max_length`` nodes."""
    import networkx as nx

    H = G.subgraph([n for n, k in G.nodes(data="kind") if k == "antibody"])
    return sorted((c for c in nx.simple_cycles(H, length_bound=max_length)), key=lambda c: (len(c), c))


def components(G: nx.DiGraph) -> list[list[str]]:
    """Strongly connected components with more than one node, largest first."""
    import networkx as nx

    comps = [sorted(c) for c in nx.strongly_connected_components(G) if len(c) > 1]
    return sorted(comps, key=lambda c: (-len(c), c))


def centrality(G: nx.DiGraph) -> dict[str, dict[str, float]]:
    """In/out degree centrality, and betweenness with edge length 1/|weight| (strong links are short)."""
    import networkx as nx

    H = nx.DiGraph()
    H.add_nodes_from(G.nodes)
    H.add_edges_from((u, v, {"length": 1.0 / abs(d["weight"])}) for u, v, d in G.edges(data=True) if d["weight"])
    btw = nx.betweenness_centrality(H, weight="length")
    ind, outd = nx.in_degree_centrality(G), nx.out_degree_centrality(G)
    return {n: {"in_degree": ind[n], "out_degree": outd[n], "betweenness": btw[n]} for n in G.nodes}


def analyse(G: nx.DiGraph, top: int = 5) -> dict[str, Any]:
    """Everything above, as plain data (JSON-serialisable)."""
    kinds = {k: sum(1 for _, _, d in G.edges(data=True) if d["kind"] == k) for k in ("paratope", "idiotope")}
    return {
        "nodes": G.number_of_nodes(),
        "edges": G.number_of_edges(),
        "edges_by_kind": kinds,
        "strongest": strongest(G, top),
        "strongest_idiotope": strongest(G, top, "idiotope"),
        "strengths": strengths(G),
        "cycles": cycles(G),
        "components": components(G),
        "centrality": centrality(G),
    }


def export_graph(G: nx.DiGraph, path: str | Path) -> Path:
    """Write ``G`` as GraphML (``.graphml``) or GEXF (``.gexf``), chosen by the suffix."""
    import networkx as nx

    path = Path(path)
    if path.suffix not in (".graphml", ".gexf"):
        raise ValueError(f"graph file must end in .graphml or .gexf, got {path.name!r}")
    with atomic_write(path, "wb", what="graph file") as fh:  # a failed write leaves no half a file
        (nx.write_graphml if path.suffix == ".graphml" else nx.write_gexf)(G, fh)
    return path


def format_analysis(a: dict[str, Any]) -> str:
    """The analysis as text for the terminal."""
    lines = [
        f"{a['nodes']} nodes, {a['edges']} edges ({a['edges_by_kind']['paratope']} antigen->antibody, "
        f"{a['edges_by_kind']['idiotope']} antibody->antibody)"
    ]
    for title, key in (("strongest stimulators", "stimulators"), ("strongest suppressors", "suppressors")):
        lines.append(f"{title}:")
        lines += [f"  {u:>16} -> {v:<16} {w:+.2f}" for u, v, w in a["strongest"][key]]
    lines.append("antibody-antibody edges (strongest):")
    for key in ("stimulators", "suppressors"):
        lines += [f"  {u:>16} -> {v:<16} {w:+.2f}" for u, v, w in a["strongest_idiotope"][key]]
    lines.append("strength of every linked node (in: +stim/-sup, out: +stim/-sup):")
    for node, s in a["strengths"].items():
        if any(s.values()):
            lines.append(
                f"  {node:>16}  in {s['in_stim']:+.2f}/{s['in_sup']:+.2f}  out {s['out_stim']:+.2f}/{s['out_sup']:+.2f}"
            )
    lines.append(f"cycles (<= 4 antibodies): {len(a['cycles'])}")
    lines += [f"  {' -> '.join(c + c[:1])}" for c in a["cycles"][:10]]
    lines.append(f"strongly connected components: {len(a['components'])}")
    lines += [f"  {{{', '.join(c)}}}" for c in a["components"]]
    top = sorted(a["centrality"].items(), key=lambda kv: -kv[1]["betweenness"])[:5]
    lines.append("highest betweenness:")
    lines += [f"  {n:>16}  {c['betweenness']:.3f}" for n, c in top]
    return "\n".join(lines)

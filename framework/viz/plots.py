"""Figures of a decision trace (``immunav run --trace``, ``immunav plot``, ``immunav run --plots``), headless.

- **trajectory**: the room (walls, door frames, obstacles, goal shaded), the start, the path coloured by the
  behaviour that drove each step, collisions marked; one panel per cycle (at most :data:`MAX_PANELS`, evenly
  chosen, for a long run).
- **timeline**: the antigens present at each decision, the antibody concentrations (``c_*`` fields of the
  idiotypic arbiter's trace) with the winner of each decision marked, and the behaviour chosen; cycles side by
  side on one time axis (the first :data:`MAX_DECISIONS` decisions).
- **network**: an arbiter's ``interaction_graph()`` (:mod:`~immunav.framework.analysis.graph`): antigens →
  antibodies (paratope) and antibody ↔ antibody (idiotope) edges, green for stimulation and red for
  suppression, their width the affinity's size.

A trace is a list of dicts, one per robot per decision (:func:`~immunav.framework.run_cycles`' ``trace``); a
JSON-lines trace file starts with a header line (``{"immunav_trace": 1, ...}``) naming the scenario, the arbiter
and their options, from which the room and the network are rebuilt (:func:`read_trace`).
"""

from __future__ import annotations

import csv
import json
import stat
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from ..nav.antigens import Antigen
from ..nav.behaviours import Behaviour
from ..plugins.scenario import Scenario
from ..sim.geometry import Arena

__all__ = [
    "Trace",
    "TraceError",
    "read_trace",
    "arena_for",
    "trajectory_figure",
    "timeline_figure",
    "network_figure",
    "write_trace_plots",
    "MAX_PANELS",
    "MAX_DECISIONS",
    "TRACE_FORMAT",
]

TRACE_FORMAT = 1  # the header line's "immunav_trace" value
MAX_PANELS = 12
MAX_DECISIONS = 6000
_BEHAVIOURS = [b.name.lower() for b in Behaviour]
_ANTIGENS = [a.name.lower() for a in Antigen]
_KIND_COLOURS = {"wall": "#78786f", "door_frame": "#8c5a32", "obstacle": "#4d994d"}


class TraceError(DataError, ValueError):
    """A trace file that cannot be read or plotted; the message names the file and what is wrong."""


@dataclass
class Trace:
    """A trace file's header (None for CSV traces and traces written before headers) and its decision records."""

    header: dict[str, Any] | None
    records: list[dict[str, Any]]

    def seeds(self) -> list[int]:
        return sorted({int(r.get("seed", 0)) for r in self.records})


_INTS = ("seed", "cycle", "robot", "collisions", "running", "chosen")
_FLOATS = ("t", "x", "y", "yaw")


def _typed(rec: dict[str, Any]) -> dict[str, Any]:
    """A CSV row's strings back into the types a JSON-lines record has."""
    out: dict[str, Any] = {}
    for k, v in rec.items():
        if v is None or v == "":
            continue
        if k in _INTS:
            out[k] = int(float(v))
        elif k in _FLOATS or k.startswith(("c_", "y_")):
            out[k] = float(v)
        elif k == "antigens":
            out[k] = [a for a in str(v).split(";") if a]
        elif v in ("True", "False"):
            out[k] = v == "True"
        else:
            out[k] = v
    return out


MAX_TRACE_BYTES = 512 * 1024 * 1024  # a trace of 1000 s at 10 Hz is ~2 MB a cycle


def read_trace(path: str | Path) -> Trace:
    """Read a ``.jsonl`` or ``.csv`` trace; errors name the file and the line."""
    path = Path(path)
    if path.suffix not in (".jsonl", ".csv"):
        raise TraceError(f"a trace file ends in .jsonl or .csv, got {path.name!r}")
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):  # a FIFO or a device (/dev/zero, /dev/full) would be read for ever
            raise TraceError(f"cannot read trace {str(path)!r}: it is not a regular file")
        if st.st_size > MAX_TRACE_BYTES:
            raise TraceError(f"cannot read trace {str(path)!r}: {st.st_size:,} bytes; at most {MAX_TRACE_BYTES:,}")
        fh = path.open(newline="")
    except OSError as exc:
        raise TraceError(f"cannot read trace {str(path)!r}: {exc.strerror}") from None
    header: dict[str, Any] | None = None
    records: list[dict[str, Any]] = []
    with fh:
        if path.suffix == ".csv":
            records = [_typed(r) for r in csv.DictReader(fh)]
        else:
            for n, line in enumerate(fh, 1):
                if not line.strip():
                    continue
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError as exc:
                    raise TraceError(f"{path.name} line {n} is not JSON: {exc.msg}") from None
                if not isinstance(rec, dict):
                    raise TraceError(f"{path.name} line {n} is not a JSON object")
                if "immunav_trace" in rec:
                    header = rec
                else:
                    records.append(rec)
    missing = [k for k in ("t", "x", "y", "chosen") if records and k not in records[0]]
    if not records:
        raise TraceError(f"trace {str(path)!r} holds no decisions")
    if missing:
        raise TraceError(
            f"trace {str(path)!r} has no {', '.join(missing)} field(s): it was written by an immunav without poses "
            "in traces; write it again with immunav run --trace"
        )
    return Trace(header, records)


def arena_for(scenario: Scenario, seed: int) -> Arena:
    """The arena a :class:`~immunav.framework.Simulation` builds for ``seed`` (its first seed stream), without
    a physics client."""
    return scenario.make_arena(np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0]))


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _behaviour_colours() -> dict[int, Any]:
    cmap = _plt().get_cmap("tab20")
    return {i: cmap(i % 20) for i in range(len(_BEHAVIOURS))}


def _draw_room(ax: Any, arena: Arena) -> None:
    from matplotlib.patches import Circle, Rectangle

    for g in arena.goals:
        ax.add_patch(Rectangle((g.xmin, g.ymin), g.xmax - g.xmin, g.ymax - g.ymin, color="#e2f2e2", zorder=0))
    for s in arena.start_regions:
        ax.add_patch(
            Rectangle(
                (s.xmin, s.ymin), s.xmax - s.xmin, s.ymax - s.ymin, color="#ececf8", zorder=0, label="start region"
            )
        )
    for bx in arena.boxes:
        ax.add_patch(
            Rectangle(
                (bx.cx - bx.hx, bx.cy - bx.hy), 2 * bx.hx, 2 * bx.hy, color=_KIND_COLOURS.get(bx.kind, "grey"), zorder=2
            )
        )
    for c in arena.cylinders:
        ax.add_patch(Circle((c.cx, c.cy), c.radius, color=_KIND_COLOURS.get(c.kind, "grey"), zorder=2))
    b = arena.bounds
    ax.set_xlim(b.xmin - 0.03, b.xmax + 0.03)
    ax.set_ylim(b.ymin - 0.03, b.ymax + 0.03)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)


def _by_cycle(records: Sequence[dict[str, Any]], robot: int | None = None) -> dict[int, list[dict[str, Any]]]:
    out: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        if robot is None or int(r.get("robot", 0)) == robot:
            out[int(r.get("cycle", 0))].append(r)
    return dict(sorted(out.items()))


def _chosen_panels(cycles: list[int]) -> list[int]:
    if len(cycles) <= MAX_PANELS:
        return cycles
    idx = np.unique(np.linspace(0, len(cycles) - 1, MAX_PANELS).round().astype(int))
    return [cycles[i] for i in idx]


def trajectory_figure(records: Sequence[dict[str, Any]], arena: Arena, title: str = "") -> Any:
    """The path of every robot in every cycle of one seed's records (panels: cycles)."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    plt = _plt()
    colours = _behaviour_colours()
    cycles = _by_cycle(records)
    shown = _chosen_panels(list(cycles))
    cols = min(len(shown), 4)
    rows = -(-len(shown) // cols)
    b = arena.bounds
    aspect = (b.ymax - b.ymin) / (b.xmax - b.xmin)
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.3 * cols + 2.0, 3.3 * aspect * rows + 0.8), squeeze=False, layout="constrained"
    )
    used: set[int] = set()
    collided = False
    for ax, cyc in zip(axes.flat, shown):
        _draw_room(ax, arena)
        recs = cycles[cyc]
        for robot in sorted({int(r.get("robot", 0)) for r in recs}):
            rr = [r for r in recs if int(r.get("robot", 0)) == robot]
            xy = np.array([[r["x"], r["y"]] for r in rr])
            # the segment into record k was driven by the behaviour record k says was running
            beh = [int(r.get("running", r["chosen"])) for r in rr[1:]]
            beh = [b if b >= 0 else int(r["chosen"]) for b, r in zip(beh, rr[:-1])]
            if len(xy) > 1:
                segs = np.stack([xy[:-1], xy[1:]], axis=1)
                ax.add_collection(
                    LineCollection(list(segs), colors=[colours[k] for k in beh], linewidths=1.6, zorder=3)
                )
                used.update(beh)
            ax.plot(*xy[0], marker="o", ms=6, mfc="white", mec="black", zorder=4)
            ax.plot(*xy[-1], marker="s", ms=5, color="black", zorder=4)
            prev = int(rr[0].get("collisions", 0))
            for r in rr[1:]:
                n = int(r.get("collisions", 0))
                if n > prev:
                    ax.plot(r["x"], r["y"], marker="x", ms=8, mew=2, color="red", zorder=5)
                    collided = True
                prev = n
        last = recs[-1]["t"]
        ax.set_title(f"cycle {cyc + 1}: {last:.1f} s", fontsize=9)
    for ax in list(axes.flat)[len(shown) :]:
        ax.axis("off")
    handles = [Line2D([], [], color=colours[k], lw=3, label=_BEHAVIOURS[k]) for k in sorted(used)]
    handles += [
        Line2D([], [], marker="o", ls="", mfc="white", mec="black", label="start"),
        Line2D([], [], marker="s", ls="", color="black", label="last decision"),
    ]
    if collided:
        handles.append(Line2D([], [], marker="x", ls="", mew=2, color="red", label="collision"))
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False)
    more = f" ({len(shown)} of {len(cycles)} cycles)" if len(shown) < len(cycles) else ""
    fig.suptitle((title + more).strip(), fontsize=10)
    return fig


def timeline_figure(records: Sequence[dict[str, Any]], robot: int = 0, title: str = "") -> Any:
    """Antigens present, antibody concentrations with the winner marked, and the behaviour chosen, over time."""
    plt = _plt()
    colours = _behaviour_colours()
    recs = [r for r in records if int(r.get("robot", 0)) == robot][:MAX_DECISIONS]
    if not recs:
        raise TraceError(f"the trace has no decisions of robot {robot}")
    t_arr, starts = _run_times(recs)
    conc = sorted({k for r in recs for k in r if k.startswith("c_")}, key=lambda k: _order(k[2:]))
    n = 3 if conc else 2
    fig, axes = plt.subplots(
        n,
        1,
        figsize=(10, 1.9 + 1.6 * n),
        sharex=True,
        gridspec_kw={"height_ratios": [1.1, 2.2, 0.5] if conc else [1.1, 0.5]},
    )
    dt = float(np.median(np.diff(t_arr))) if len(t_arr) > 1 else 0.1
    _antigens_panel(axes[0], recs, t_arr, dt)
    if conc:
        _concentrations_panel(axes[1], recs, t_arr, conc, colours)
    _chosen_panel(axes[-1], recs, t_arr, dt, colours, legend=not conc)
    axes[-1].set_xlabel(
        "simulated time over the run (s)" + ("; cycles begin at the dotted lines" if len(starts) > 1 else "")
    )
    for a in axes:
        for s in starts[1:]:
            a.axvline(s, color="black", ls=":", lw=0.8)
    cut = len([r for r in records if int(r.get("robot", 0)) == robot]) > len(recs)
    fig.suptitle((title + (f" (first {MAX_DECISIONS} decisions)" if cut else "")).strip(), fontsize=10)
    fig.tight_layout()
    return fig


def _run_times(recs: Sequence[dict[str, Any]]) -> tuple[np.ndarray, list[float]]:
    """One time axis over the cycles (each cycle starts where the previous one ended): each decision's time on
    it and the cycles' starts."""
    offsets: dict[int, float] = {}
    t_run, starts = [], []
    end = 0.0
    for r in recs:
        c = int(r.get("cycle", 0))
        if c not in offsets:
            offsets[c] = end
            starts.append(end)
        t = offsets[c] + float(r["t"])
        t_run.append(t)
        end = t + 0.1
    return np.array(t_run), starts


def _antigens_panel(ax: Any, recs: Sequence[dict[str, Any]], t_arr: np.ndarray, dt: float) -> None:
    present = {a: np.array([a in r.get("antigens", ()) for r in recs]) for a in _ANTIGENS}
    for row, a in enumerate(_ANTIGENS):
        on = np.flatnonzero(present[a])
        if len(on):
            ax.broken_barh([(t_arr[k], dt) for k in on], (row - 0.4, 0.8), color="tab:purple")
    ax.set_yticks(range(len(_ANTIGENS)), _ANTIGENS, fontsize=7)
    ax.set_ylim(-0.6, len(_ANTIGENS) - 0.4)
    ax.invert_yaxis()
    ax.set_title("antigens present", fontsize=9, loc="left")


def _concentrations_panel(
    ax: Any, recs: Sequence[dict[str, Any]], t_arr: np.ndarray, conc: list[str], colours: dict[int, Any]
) -> None:
    for k in conc:
        name = k[2:]
        ax.plot(
            t_arr, [float(r.get(k, np.nan)) for r in recs], lw=1.1, color=colours.get(_order(name), "grey"), label=name
        )
    win = [(t, r) for t, r in zip(t_arr, recs) if "winner" in r and f"c_{r['winner']}" in r]
    if win:
        ax.scatter(
            [t for t, _ in win],
            [float(r[f"c_{r['winner']}"]) for _, r in win],
            s=7,
            c=[colours.get(_order(r["winner"]), "grey") for _, r in win],
            edgecolors="black",
            linewidths=0.3,
            zorder=3,
            label="winner",
        )
    ax.set_ylabel("concentration", fontsize=8)
    ax.set_title("antibody concentrations (dots: the winner of each decision)", fontsize=9, loc="left")
    ax.legend(fontsize=6, ncol=7, loc="upper center", bbox_to_anchor=(0.5, -0.08), frameon=False)
    ax.tick_params(labelsize=7)


def _chosen_panel(
    ax: Any, recs: Sequence[dict[str, Any]], t_arr: np.ndarray, dt: float, colours: dict[int, Any], *, legend: bool
) -> None:
    chosen = [int(r["chosen"]) for r in recs]
    ax.bar(t_arr, np.ones(len(t_arr)), width=dt, align="edge", color=[colours[c] for c in chosen])
    ax.set_yticks([])
    ax.set_title("behaviour chosen" if legend else "behaviour chosen (colours as above)", fontsize=9, loc="left")
    if legend:  # no concentration panel above to show the colours
        from matplotlib.lines import Line2D

        used = sorted(set(chosen))
        ax.legend(
            handles=[Line2D([], [], color=colours[k], lw=4, label=_BEHAVIOURS[k]) for k in used],
            fontsize=6,
            ncol=6,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.5),
            frameon=False,
        )


def _order(name: str) -> int:
    return _BEHAVIOURS.index(name) if name in _BEHAVIOURS else len(_BEHAVIOURS)


def _antigen_order(name: str) -> int:
    return _ANTIGENS.index(name) if name in _ANTIGENS else len(_ANTIGENS)


def network_figure(G: Any, title: str = "") -> Any:
    """The antibody network: antigens → antibodies (paratope) on the left, antibody ↔ antibody (idiotope) on
    the right; green stimulates, red suppresses, width ∝ |affinity| (each panel scaled to its largest)."""
    import networkx as nx

    plt = _plt()
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 7))
    antigens = sorted((n for n, d in G.nodes(data=True) if d.get("kind") == "antigen"), key=_antigen_order)
    antibodies = sorted((n for n, d in G.nodes(data=True) if d.get("kind") == "antibody"), key=_order)
    for ax, kind, nodes in ((left, "paratope", antigens + antibodies), (right, "idiotope", antibodies)):
        H = G.subgraph(nodes)
        edges = [(u, v, d) for u, v, d in H.edges(data=True) if d.get("kind") == kind and d.get("weight")]
        if kind == "paratope":  # two columns, each in the paper's order, spread over the same height
            pos = {n: np.array([0.0, -k / max(1, len(antigens) - 1)]) for k, n in enumerate(antigens)}
            pos |= {n: np.array([1.0, -k / max(1, len(antibodies) - 1)]) for k, n in enumerate(antibodies)}
        else:
            pos = nx.circular_layout(antibodies)  # the paper's order round the circle
        top = max((abs(d["weight"]) for *_e, d in edges), default=1.0) or 1.0
        nx.draw_networkx_nodes(
            H,
            pos,
            ax=ax,
            nodelist=[n for n in nodes if n in antigens],
            node_color="#d9c7ef",
            node_size=300,
            node_shape="s",
        )
        nx.draw_networkx_nodes(
            H, pos, ax=ax, nodelist=[n for n in nodes if n in antibodies], node_color="#cfe3f5", node_size=300
        )
        nx.draw_networkx_labels(H, pos, ax=ax, font_size=7)
        for sign, colour in ((1, "tab:green"), (-1, "tab:red")):
            es = [(u, v) for u, v, d in edges if np.sign(d["weight"]) == sign]
            ws = [0.4 + 3.6 * abs(d["weight"]) / top for u, v, d in edges if np.sign(d["weight"]) == sign]
            if es:
                nx.draw_networkx_edges(
                    H,
                    pos,
                    ax=ax,
                    edgelist=es,
                    width=ws,
                    edge_color=colour,
                    alpha=0.6,
                    arrows=True,
                    arrowsize=8,
                    connectionstyle="arc3,rad=0.08",
                    node_size=300,
                )
        n_pos = sum(d["weight"] > 0 for *_e, d in edges)
        ax.set_title(
            f"{kind}: {n_pos} stimulating, {len(edges) - n_pos} suppressing edges (max |w| {top:.3g})", fontsize=9
        )
        ax.axis("off")
    fig.suptitle(title or "antibody network (green: stimulation, red: suppression; width: |affinity|)", fontsize=10)
    fig.tight_layout()
    return fig


def write_trace_plots(
    records: Sequence[dict[str, Any]],
    out_dir: str | Path,
    arena: Callable[[int], Arena],
    *,
    graphs: Callable[[int], Any] | None = None,
    label: str = "",
    formats: Sequence[str] = ("png",),
) -> list[Path]:
    """Write ``trajectory``, ``timeline`` and (when ``graphs`` gives one) ``network`` figures of every seed in
    ``records`` to ``out_dir``; with several seeds the files are prefixed ``seed<S>_``. ``arena(seed)`` gives
    the room, ``graphs(seed)`` the network (or None). Returns the files written."""
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    by_seed: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        by_seed[int(r.get("seed", 0))].append(r)
    written: list[Path] = []
    for seed, recs in sorted(by_seed.items()):
        prefix = f"seed{seed}_" if len(by_seed) > 1 else ""
        what = f"{label}, seed {seed}".lstrip(", ")
        figs = {
            "trajectory": trajectory_figure(recs, arena(seed), f"{what}: path coloured by the behaviour running"),
            "timeline": timeline_figure(recs, int(recs[0].get("robot", 0)), f"{what}: robot {recs[0].get('robot', 0)}"),
        }
        G = graphs(seed) if graphs is not None else None
        if G is not None:
            figs["network"] = network_figure(G, getattr(G, "graph", {}).get("title", ""))
        for stem, fig in figs.items():
            for fmt in formats:
                path = out / f"{prefix}{stem}.{fmt}"
                fig.savefig(path, dpi=110)
                written.append(path)
            plt.close(fig)
    return written

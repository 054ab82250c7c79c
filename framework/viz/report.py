"""One self-contained HTML page of a results database (``immunav report results.sqlite -o report.html``).

The page needs no server and no network: its figures are PNGs inside it (base64 ``data:`` URIs), its style is
inline, it has no script. It holds the summary table (cycles passed with their 95 % Wilson interval, times,
collisions, L_f), the pairwise Mann–Whitney tests with Holm-adjusted p-values (:mod:`~.batch.summary`), the
distributions per arbiter and scenario (:func:`~.batch.plots.write_plots`) and each seed's run, learning curves
when the rows are runs of cycles, training histories (``immunav train``'s mapping files: given, or named by an
arbiter option of the rows), and every run that failed a cycle or collided, with the command that replays it:
``immunav run ...`` when the run's settings are all options of ``immunav run``, else
``immunav bench --replay ROW --db FILE``.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import json
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..batch.jobs import JobConfig
from ..batch.plots import has_cycles, history_figure, learning_figure, per_seed_figure
from ..batch.sim_json import current_sim_dict, sim_config_to_dict
from ..batch.summary import GroupSummary, PairTest, cycles_of, pairwise, summarise
from ..batch.worker import package_versions
from ..runner.sim_options import sim_options
from ..runner.simulation import SimConfig
from ..validation import atomic_write

__all__ = ["write_report", "render_report", "replay_argv", "training_histories", "MAX_LISTED"]

MAX_LISTED = 500  # failed/collided runs listed in full; beyond that the page says how many more

# SimConfig fields (dotted, as in sim_config_to_dict) that `immunav run` sets, and the option that sets each.
_RUN_OPTIONS = {".".join(o.path): f"--{o.spec.name}" for o in sim_options()}


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flat(v, f"{prefix}{k}.")
        else:
            out[prefix + k] = v
    return out


def _text(v: Any) -> str | None:
    """An option value as ``immunav run`` parses it back, or None for one it cannot take."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "none"
    if isinstance(v, (int, float, str)):
        return repr(v) if isinstance(v, float) else str(v)
    return None


def replay_argv(row: Any) -> list[str] | None:
    """The ``immunav run`` arguments that run a stored row again exactly (the same metrics), or None when its
    settings include one ``immunav run`` has no option for (then ``immunav bench --replay`` does it)."""
    c = row.config
    if JobConfig.from_dict(c).team:
        return None
    argv = ["run", "--scenario", c["scenario"], "--arbiter", c["arbiter"], "--seed", str(row.seed)]
    for kind in ("scenario", "arbiter"):
        defaults = c.get(f"{kind}_defaults", {})
        for k, v in sorted(c[f"{kind}_options"].items()):
            if k in defaults and defaults[k] == v:
                continue
            text = _text(v)
            if text is None:
                return None
            argv += [f"--{kind}-opt", f"{k}={text}"]
    ours, base = _flat(current_sim_dict(c["sim"])), _flat(sim_config_to_dict(SimConfig()))
    for key in sorted(set(ours) | set(base)):
        if ours.get(key) == base.get(key):
            continue
        flag = _RUN_OPTIONS.get(key)
        text = _text(ours.get(key))
        if flag is None or text is None or ours.get(key) is None:
            return None
        argv += [flag, text]
    return argv


def training_histories(rows: Sequence[Any], files: Sequence[str | Path] = ()) -> dict[str, list[dict[str, Any]]]:
    """Fitness histories of mapping files written by ``immunav train`` (``provenance.history``): the ``files``
    given, and any existing ``.json`` file an arbiter option of the rows names."""
    named = [Path(f) for f in files]
    for r in rows:
        for v in r.config.get("arbiter_options", {}).values():
            if isinstance(v, str) and v.endswith(".json") and Path(v).is_file() and Path(v) not in named:
                named.append(Path(v))
    out: dict[str, list[dict[str, Any]]] = {}
    for path in named:
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        hist = (data.get("provenance") or {}).get("history") if isinstance(data, dict) else None
        if isinstance(hist, list) and all(isinstance(h, dict) and "best" in h for h in hist):
            out[str(path)] = hist
    return out


def _png(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _distribution_images(rows: Sequence[Any], groups: Sequence[GroupSummary]) -> list[tuple[str, str]]:
    import tempfile

    from ..batch.plots import write_plots

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in write_plots(rows, groups, tmp, formats=("png",)):
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            out.append((Path(path).stem, "data:image/png;base64," + data))
    return out


def _table(head: Sequence[str], body: Sequence[Sequence[str]], cls: str = "") -> str:
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    trs = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in body)
    return f'<div class="scroll"><table class="{cls}"><thead><tr>{th}</tr></thead><tbody>{trs}</tbody></table></div>'


def _time(t: float | None) -> str:
    return "–" if t is None else f"{t:.1f} s"


def _summary_rows(groups: Sequence[GroupSummary]) -> list[list[str]]:
    e = html.escape
    return [
        [
            e(g.scenario),
            e(g.settings),
            f"<b>{e(g.arbiter)}</b>",
            str(g.runs),
            str(g.cycles),
            f"{g.passes} ({100 * g.success_rate:.1f} %)",
            f"{100 * g.success_low:.1f}–{100 * g.success_high:.1f} %",
            _time(g.mean_pass_time_s),
            _time(g.median_pass_time_s),
            f"{g.collisions_per_run:.2f}",
            _time(g.mean_time_s),
            f"{g.mean_fitness:.3e}",
        ]
        for g in groups
    ]


def _pair_rows(tests: Sequence[PairTest]) -> list[list[str]]:
    e = html.escape
    return [
        [
            *(e(t.scenario), e(t.settings), e(t.a), e(t.b), t.measure, f"{t.n_a}/{t.n_b}", f"{t.u:.1f}", f"{t.p:.3g}"),
            f"<b>{t.p_holm:.3g}</b>" if t.p_holm < 0.05 else f"{t.p_holm:.3g}",
        ]
        for t in tests
    ]


def _trouble(rows: Sequence[Any], db: str) -> tuple[list[list[str]], int]:
    """Runs that failed a cycle or collided, each with the command that replays it."""
    e = html.escape
    bad = [
        r
        for r in rows
        if r.metrics["collisions"] > 0 or not all(c["passed"] for c in cycles_of(r.metrics)) or not cycles_of(r.metrics)
    ]
    bad.sort(key=lambda r: (r.scenario, r.settings, r.arbiter, r.seed))
    out = []
    for r in bad[:MAX_LISTED]:
        cs = cycles_of(r.metrics)
        argv = replay_argv(r)
        cmd = "immunav " + shlex.join(argv) if argv else f"immunav bench --replay {r.id} --db {shlex.quote(db)}"
        what = []
        if not all(c["passed"] for c in cs) or not cs:
            what.append(f"{sum(not c['passed'] for c in cs)} of {len(cs)} cycle(s) failed")
        if r.metrics["collisions"]:
            what.append(f"{r.metrics['collisions']} collision(s)")
        out.append(
            [
                e(r.scenario),
                e(r.settings),
                e(r.arbiter),
                str(r.seed),
                str(r.id),
                e(", ".join(what)),
                _time(r.metrics["time_s"]),
                f'<code class="cmd">{e(cmd)}</code>',
            ]
        )
    return out, len(bad)


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:1.5em auto;max-width:1200px;
padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em;margin-bottom:.2em} h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
.meta{color:#666;font-size:.9em} table{border-collapse:collapse;font-size:.8em;margin:.6em 0}
th,td{border:1px solid #ddd;padding:.25em .5em;text-align:left;vertical-align:top}
td:nth-child(n+4){white-space:nowrap} .scroll{overflow-x:auto} th{background:#f3f3f0}
tbody tr:nth-child(even){background:#fafaf8} img{max-width:100%;height:auto;display:block;margin:.6em 0;
border:1px solid #eee} code.cmd{font-size:.85em;white-space:pre-wrap;word-break:break-all} .note{color:#555;
font-size:.9em} .row{display:flex;flex-wrap:wrap;gap:.6em} .row img{flex:1 1 30%;min-width:300px;
max-width:100%;margin:0}
"""


def render_report(
    rows: Sequence[Any], *, db: str = "results.sqlite", histories: Sequence[str | Path] = (), title: str | None = None
) -> str:
    """The report of ``rows`` (:meth:`~.batch.ResultStore.rows`) as one HTML document."""
    if not rows:
        raise ValueError("no rows to report")
    e = html.escape
    groups = summarise(rows)
    tests = pairwise(rows)
    parts: list[str] = []
    commits = sorted({r.git_commit or "?" for r in rows})
    when = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    title = title or f"immunav report: {Path(db).name}"
    parts.append(f"<h1>{e(title)}</h1>")
    parts.append(
        f'<p class="meta">{len(rows)} runs from <code>{e(db)}</code>; {len(groups)} groups (arbiter × scenario × '
        f"settings); recorded at commit(s) {e(', '.join(commits))}; page made {e(when)} by immunav "
        f"{e(package_versions()['immunav'])}.</p>"
    )
    parts.append('<h2 id="summary">Summary</h2>')
    parts.append(
        '<p class="note">A row is one run of the paper\'s protocol (a single pass is a run of one cycle). Cycles '
        "passed with a 95 % Wilson interval over cycles; time to pass of the cycles that passed; L_f = 1/(ΣL_t + "
        "ΣL_c) of a run (paper eq. 1).</p>"
    )
    head = ["scenario", "settings", "arbiter", "runs", "cycles", "passed", "95 % CI", "time to pass", "median"]
    head += ["collisions/run", "run time", "mean L_f"]
    parts.append(_table(head, _summary_rows(groups), "summary"))
    parts += _sections(rows, groups, tests, db, histories)
    body = "\n".join(parts)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<link rel="icon" href="data:,"><title>{e(title)}</title><style>{_CSS}</style></head>'
        f"<body>\n{body}\n</body></html>\n"
    )


def _sections(
    rows: Sequence[Any], groups: list[GroupSummary], tests: list[PairTest], db: str, histories: Sequence[str | Path]
) -> list[str]:
    """The report after its summary: pairwise tests, figures, failed and collided runs."""
    e = html.escape
    parts: list[str] = []
    if tests:
        parts.append('<h2 id="tests">Pairwise tests</h2>')
        parts.append(
            '<p class="note">Two-sided Mann–Whitney U within a scenario and settings, on every run\'s simulated '
            "time (a failed cycle at the time limit) and on L_f; p-values Holm-adjusted over all pairs and both "
            "measures (bold: &lt; 0.05).</p>"
        )
        head = ["scenario", "settings", "a", "b", "measure", "n", "U", "p", "p (Holm)"]
        parts.append(_table(head, _pair_rows(tests), "tests"))
    parts.append('<h2 id="distributions">Distributions per arbiter and scenario</h2>')
    imgs = "".join(f'<img alt="{e(stem)}" src="{uri}">' for stem, uri in _distribution_images(rows, groups))
    parts.append(f'<div class="row">{imgs}</div>')
    parts.append(f'<img alt="each seed\'s run" src="{_png(per_seed_figure(rows))}">')
    if has_cycles(rows):
        parts.append('<h2 id="learning">Learning curves</h2>')
        parts.append(f'<img alt="learning curves" src="{_png(learning_figure(rows))}">')
    hist = training_histories(rows, histories)
    if hist:
        parts.append('<h2 id="training">Training history</h2>')
        parts.append(f'<img alt="training history" src="{_png(history_figure(hist))}">')
    trouble, n_bad = _trouble(rows, db)
    parts.append('<h2 id="failures">Failed and collided runs</h2>')
    if n_bad:
        more = f" (the first {MAX_LISTED} are listed)" if n_bad > MAX_LISTED else ""
        parts.append(
            f'<p class="note">{n_bad} run(s) failed a cycle or collided{more}. Each command runs that seed again '
            "with the same settings; add <code>--trace t.jsonl</code>, <code>--plots DIR</code> or "
            "<code>--record run.mp4</code> to see it.</p>"
        )
        head = ["scenario", "settings", "arbiter", "seed", "row", "what", "run time", "replay"]
        parts.append(_table(head, trouble, "trouble"))
    else:
        parts.append('<p class="note">None: every cycle of every run passed without a collision.</p>')
    return parts


def write_report(
    rows: Sequence[Any],
    path: str | Path,
    *,
    db: str = "results.sqlite",
    histories: Sequence[str | Path] = (),
    title: str | None = None,
) -> Path:
    """Write :func:`render_report` to ``path`` through :func:`~immunav.framework.validation.atomic_write` (a fresh
    temporary file beside it, never a fixed name a symlink could have been planted at, renamed into place)."""
    path = Path(path)
    text = render_report(rows, db=db, histories=histories, title=title)
    with atomic_write(path, encoding="utf-8", what="report") as fh:
        fh.write(text)
    return path

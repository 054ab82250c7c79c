"""The loop of ``immunav run`` over its seeds, for one robot and a team alike: a run per seed with fresh
arbiters, every decision record tagged with its seed, the trace flushed after each run, a failure named by
its seed."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator
from typing import Any

from ..errors import ImmunavError
from ..runner.episode import RunResult, run_cycles
from ..runner.simulation import SimConfig, Simulation
from .failures import RunFailure
from .trace import TraceWriter

__all__ = ["each_run"]


def each_run(
    a: argparse.Namespace,
    sim: Simulation,
    cfg: SimConfig,
    arbiters_of_run: Callable[[int], Any],
    what: str,
    *,
    trace: TraceWriter | None = None,
    keep: list[dict[str, Any]] | None = None,
    on_step: Callable[[Any], None] | None = None,
) -> Iterator[tuple[int, Any, RunResult]]:
    """``(seed, arbiters, result)`` for seeds ``a.seed`` .. ``a.seed + a.episodes - 1``.

    ``arbiters_of_run(i)`` gives the i-th run's arbiter (or list, a team's): every run starts from arbiters as
    configured, nothing learnt is carried over. Records go to ``trace`` and ``keep`` with a ``seed`` field; a
    run's exception that is not an :class:`~immunav.framework.errors.ImmunavError` becomes a
    :class:`~.failures.RunFailure` naming the seed and ``what`` ran (``arbiter random``, ``team a,b``)."""
    for i, seed in enumerate(range(a.seed, a.seed + a.episodes)):
        arbs = arbiters_of_run(i)

        def tagged(rec: dict[str, Any], seed: int = seed) -> None:
            rec = {"seed": seed, **rec}
            if trace is not None:
                trace(rec)
            if keep is not None:
                keep.append(rec)

        recording = trace is not None or keep is not None
        try:
            res = run_cycles(
                sim.scenario, arbs, seed, cfg, trace=tagged if recording else None, sim=sim, on_step=on_step
            )
        except Exception as exc:
            if isinstance(exc, ImmunavError):  # a usage error found while running: reported as such
                raise
            raise RunFailure(f"seed {seed}, {what} in scenario {a.scenario}") from exc
        if trace is not None:
            trace.flush()  # a full disk is reported before this run's result is
        yield seed, arbs, res

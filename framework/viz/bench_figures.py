"""Deprecated: the report's figures of stored runs are in :mod:`immunav.framework.batch.plots`, beside the
distributions (``write_plots``); this module re-exports them and warns once on import."""

from __future__ import annotations

import warnings

from ..batch.plots import has_cycles, history_figure, learning_figure, per_seed_figure

__all__ = ["per_seed_figure", "learning_figure", "history_figure", "has_cycles"]

warnings.warn(
    "immunav.framework.viz.bench_figures is deprecated: import these figures from immunav.framework.batch.plots",
    DeprecationWarning,
    stacklevel=2,
)

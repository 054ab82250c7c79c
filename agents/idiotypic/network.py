"""Farmer's idiotypic network dynamics (paper eq. 2; Farmer, Packard & Perelson 1986).

For N antibodies of concentration ``c`` and L antigens of concentration ``y`` (1 when present, 0 when not)::

    dc_i/dt = b [ Σ_j m_ji c_i c_j  −  k1 Σ_m m_im c_i c_m  +  Σ_p m_pi c_i y_p ]  −  k2 c_i

``idiotope[j, i]`` (m_ji) is how strongly antibody i's paratope recognises antibody j's idiotope: recognising j
stimulates i, and being recognised by i suppresses j (weighed by k1). ``paratope[i, p]`` (m_pi) is antibody i's
affinity for antigen p (negative: the antigen inhibits it). Written with one matrix, the bracket is
``c_i (W c + P y)_i`` with ``W = Mᵀ − k1 M``.

Keeping concentrations finite and non-negative for any input:

- each sub-step is a *multiplicative* Euler step, ``c ← c · exp(h · rate)`` with ``rate = dc/dt / c`` held over
  the step: it is exact when the stimulation is constant, and a positive concentration stays positive whatever
  ``h`` or the affinities are;
- a floor ``c_min`` (> 0): the equation is multiplicative in c_i, so an antibody at 0 could never be stimulated
  again; the floor keeps every antibody able to respond;
- a ceiling on the total, ``c_total``: when the sum exceeds it, every antibody's part above the floor is scaled
  down by the same factor (a finite pool of resources); this never changes which antibody leads;
- non-finite inputs are rejected.

The integration is compiled (numba, in :mod:`._kernels`, imported on first use): the arbiter integrates once
per decision, and once more from the same concentrations without the idiotope terms to measure their
influence, so a numpy version's ~25 small array calls per integration were most of a kinematic control step. :meth:`Network.advance_reference` is
the same integration written with numpy, kept as the specification the compiled one is tested against (equal to
1e-12).

``time_scale`` is the network time integrated per decision (in ``substeps`` steps): the paper's time-scale factor (§2.2).
Too small and a new antigen cannot raise its antibody above the current winner before the robot acts; too large
and the network over-reacts to every flicker of a sensor flag (and, with strong idiotope terms, coarse steps
oscillate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Dynamics", "Network"]


MAX_SUBSTEPS = 1000  # integration steps per decision (6 by default); more only costs time


@dataclass(frozen=True)
class Dynamics:
    """Parameters of eq. 2 and of its integration."""

    b: float = 1.0
    k1: float = 1.0
    k2: float = 0.1
    time_scale: float = 3.0
    substeps: int = 6
    c_min: float = 0.01
    c_total: float = 1.0

    def __post_init__(self) -> None:
        for name in ("b", "time_scale", "c_min", "c_total"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"dynamics parameter {name} must be a finite number > 0, got {v!r}")
        for name in ("k1", "k2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"dynamics parameter {name} must be a finite number >= 0, got {v!r}")
        if not 1 <= self.substeps <= MAX_SUBSTEPS:
            raise ValueError(f"substeps must be between 1 and {MAX_SUBSTEPS}, got {self.substeps!r}")
        if self.c_min * 12 >= self.c_total:
            raise ValueError(f"c_min ({self.c_min}) must be well below c_total / 12 ({self.c_total / 12:.3g})")

    @property
    def h(self) -> float:
        """The sub-step, network time units."""
        return self.time_scale / self.substeps


class Network:
    """Antibody concentrations evolving under eq. 2; the antibody of highest concentration is the winner."""

    def __init__(self, paratope: np.ndarray, idiotope: np.ndarray, dynamics: Dynamics | None = None) -> None:
        self.paratope = np.array(paratope, dtype=float)
        self.idiotope = np.array(idiotope, dtype=float)
        n = self.paratope.shape[0]
        if self.paratope.ndim != 2 or self.idiotope.shape != (n, n):
            raise ValueError(
                f"paratope must be (N, L) and idiotope (N, N); got {self.paratope.shape} and {self.idiotope.shape}"
            )
        if not (np.isfinite(self.paratope).all() and np.isfinite(self.idiotope).all()):
            raise ValueError("affinities must be finite")
        self.dynamics = dynamics or Dynamics()
        self.n_antibodies, self.n_antigens = self.paratope.shape
        self._refresh()
        self.reset()

    def _refresh(self) -> None:
        """Recompute the combined antibody–antibody matrix (after an affinity changed)."""
        self._wb = self.dynamics.b * (self.idiotope.T - self.dynamics.k1 * self.idiotope)
        self._floor = self.dynamics.c_min * self.n_antibodies
        self._free = self.dynamics.c_total - self._floor
        self._zeros = np.zeros(self.n_antibodies)
        D = self.dynamics
        self._prm = np.array([D.b, D.k2, D.h, D.c_min, D.c_total, self._floor, self._free])

    def reset(self) -> None:
        """Every antibody at the same concentration (no antibody favoured before the first antigen)."""
        self.c = np.full(self.n_antibodies, self.dynamics.c_total / self.n_antibodies)

    # ------------------------------------------------------------------ eq. 2
    def rates(self, c: np.ndarray, y: np.ndarray, idiotope: bool = True) -> np.ndarray:
        """Per-capita growth rates (dc_i/dt)/c_i of eq. 2; ``idiotope=False`` drops the antibody–antibody terms.
        (dc/dt itself is ``c * rates(c, y)``.)"""
        return self._rates(np.asarray(c, dtype=float), self._antigen_term(np.asarray(y, dtype=float)), idiotope)

    def _antigen_term(self, y: np.ndarray) -> np.ndarray:
        D = self.dynamics
        return D.b * (self.paratope @ y) - D.k2

    def _rates(self, c: np.ndarray, antigen_term: np.ndarray, idiotope: bool) -> np.ndarray:
        return antigen_term + self._wb @ c if idiotope else antigen_term

    def advance(
        self,
        c: np.ndarray,
        y: np.ndarray,
        idiotope: bool = True,
        time: float | None = None,
        bias: np.ndarray | None = None,
    ) -> np.ndarray:
        """The concentrations after integrating ``time`` (default: one decision's ``time_scale``) from ``c``.

        Pure: ``c`` is not changed. See the module docstring for how the result stays finite and >= 0.
        ``bias`` (one number per antibody) is added to each per-capita rate for this integration: the arbiter's
        stall suppression (``docs/idiotypic.md`` §3.2); None or zeros: eq. 2 unchanged.
        """
        y, steps, h = self._check(y, time)
        D = self.dynamics
        base = self._antigen_term(y)
        if bias is not None:
            base = base + self._check_bias(bias)
        return _compiled.integrate(
            np.asarray(c, dtype=float),
            base,
            self._wb,
            h,
            steps,
            D.c_min,
            D.c_total,
            self._floor,
            self._free,
            idiotope,
        )

    def advance_pair(self, c: np.ndarray, y: np.ndarray, bias: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """One decision's integration with the idiotope terms, and the winner without them from the same ``c``
        (to measure the idiotope's influence): ``(concentrations, winner_without_idiotope)``. One compiled call.
        ``bias`` as in :meth:`advance` (both integrations get it)."""
        D = self.dynamics
        c = np.asarray(c, dtype=float)
        y = np.asarray(y, dtype=float)
        out = np.empty_like(c)
        extra = self._zeros if bias is None else self._check_bias(bias)
        alone = _compiled.decide(
            c,
            y,
            self.paratope,
            D.b,
            D.k2,
            self._wb,
            D.h,
            D.substeps,
            D.c_min,
            D.c_total,
            self._floor,
            self._free,
            out,
            extra,
        )
        if alone < 0:
            raise ValueError(f"antigen concentrations must be finite, got {y!r}")
        return out, alone

    def decision(self, y: np.ndarray, bias: np.ndarray | None = None) -> tuple[int, int, int]:
        """One decision from the present concentrations: :attr:`c` becomes :meth:`advance_pair`'s concentrations
        (one compiled call), and the result is ``(winner, winner without the idiotope terms, winner of the plain
        lookup table)``. The table's winner is ``argmax(paratope @ y)`` as numpy's product gives it, as the ``lookup``
        arbiter ranks behaviours: the compiled sums decide it unless the two highest are within their rounding of
        each other, and numpy's product then (its rounding decides exact ties). ``y``: one value per antigen, or the
        antigens' flags as they come (bool); ``bias`` as in :meth:`advance`."""
        y = y if isinstance(y, np.ndarray) else np.asarray(y)
        if y.shape != (self.n_antigens,):
            raise ValueError(f"antigen concentrations must be {self.n_antigens} numbers, got shape {y.shape}")
        out = np.empty(self.n_antibodies)
        extra = self._zeros if bias is None else self._check_bias(bias)
        winner, alone, plain = _compiled.decision(
            self.c, y, self.paratope, self._wb, self._prm, self.dynamics.substeps, out, extra
        )
        if winner < 0:
            raise ValueError(f"antigen concentrations must be finite, got {y!r}")
        self.c = out
        if plain == -2:  # the two highest sums (near-)tie: ranked as numpy's product ranks them
            plain = int((self.paratope @ y.astype(float)).argmax())
        return winner, alone, plain

    def advance_reference(
        self,
        c: np.ndarray,
        y: np.ndarray,
        idiotope: bool = True,
        time: float | None = None,
        bias: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`advance` written with numpy array operations: the specification of the compiled integration."""
        y, steps, h = self._check(y, time)
        D = self.dynamics
        base = self._antigen_term(y)
        if bias is not None:
            base = base + self._check_bias(bias)
        c = np.asarray(c, dtype=float)
        for _ in range(steps):
            c = np.maximum(c * np.exp(np.minimum(h * self._rates(c, base, idiotope), 50.0)), D.c_min)
            total = c.sum()
            if total > D.c_total:  # shrink the part above the floor: keeps the order, the floor and the total
                c = D.c_min + (c - D.c_min) * (self._free / (total - self._floor))
        return c

    def _check_bias(self, bias: np.ndarray) -> np.ndarray:
        bias = np.asarray(bias, dtype=float)
        if bias.shape != (self.n_antibodies,) or not np.isfinite(bias).all():
            raise ValueError(f"bias must be {self.n_antibodies} finite numbers, got {bias!r}")
        return bias

    def _check(self, y: np.ndarray, time: float | None) -> tuple[np.ndarray, int, float]:
        D = self.dynamics
        y = np.asarray(y, dtype=float)
        if not np.isfinite(y).all():
            raise ValueError(f"antigen concentrations must be finite, got {y!r}")
        steps = D.substeps if time is None else max(1, math.ceil(time / D.h - 1e-9))
        return y, steps, D.h if time is None else time / steps


class _Compiled:
    """The compiled integration (:mod:`._kernels`), imported on first use: importing it imports numba (about
    half a second), which ``immunav --help`` and ``import immunav.agents`` should not pay. After the first
    access the attributes are numba's dispatchers themselves."""

    def __getattr__(self, name: str) -> Any:
        from . import _kernels

        value = {"integrate": _kernels._integrate, "decide": _kernels._decide, "decision": _kernels._decision}[name]
        setattr(self, name, value)
        return value


_compiled = _Compiled()

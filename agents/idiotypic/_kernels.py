"""The compiled integration of paper eq. 2 (numba), kept apart so that numba is imported only when a network
first runs (:mod:`.network` loads this module on first use)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__: list[str] = []


@njit(cache=True, nogil=True)
def _integrate(c, base, wb, h, steps, c_min, c_total, floor, free, idiotope):  # pragma: no cover - compiled
    """``steps`` multiplicative Euler steps of eq. 2 from ``c`` (see :meth:`Network.advance_reference`)."""
    n = c.shape[0]
    out = c.copy()
    rate = np.empty(n)
    for _ in range(steps):
        for i in range(n):
            r = base[i]
            if idiotope:
                for j in range(n):
                    r += wb[i, j] * out[j]
            rate[i] = r
        total = 0.0
        for i in range(n):
            v = out[i] * math.exp(min(h * rate[i], 50.0))
            if v < c_min:
                v = c_min
            out[i] = v
            total += v
        if total > c_total:
            f = free / (total - floor)
            for i in range(n):
                out[i] = c_min + (out[i] - c_min) * f
    return out


@njit(cache=True, nogil=True)
def _decide(c, y, paratope, b, k2, wb, h, steps, c_min, c_total, floor, free, out, bias):  # pragma: no cover
    """:func:`_integrate` with the idiotope terms into ``out``, and returns the winner without them (-1 when
    ``y`` is not finite). ``bias`` is added to every per-capita rate (zeros: eq. 2 as it is, bit for bit)."""
    n, m = paratope.shape
    base = np.empty(n)
    for i in range(n):
        acc = 0.0
        for p in range(m):
            if not math.isfinite(y[p]):
                return -1
            acc += paratope[i, p] * y[p]
        base[i] = b * acc - k2 + bias[i]
    out[:] = _integrate(c, base, wb, h, steps, c_min, c_total, floor, free, True)
    alone = _integrate(c, base, wb, h, steps, c_min, c_total, floor, free, False)
    return int(np.argmax(alone))


@njit(cache=True, nogil=True)
def _decision(c, y, paratope, wb, prm, steps, out, bias):  # pragma: no cover - compiled
    """:func:`_decide` in one call, every winner out: ``out`` gets the concentrations with the idiotope terms, and
    the result is ``(winner, winner without the idiotope, winner of the plain lookup table)``, all -1 when ``y`` is
    not finite. ``prm`` is ``(b, k2, h, c_min, c_total, floor, free)``; ``y`` may be the antigens' flags themselves
    (bool), read as 0.0 and 1.0.

    The table's winner is the argmax of the same sums as the antigen term, which any order of summation ranks
    alike unless the two highest are closer than summation's rounding can move them apart (a tie or near-tie):
    then it is -2, and the caller ranks with numpy's product, as the ``lookup`` arbiter does."""
    b, k2, h, c_min, c_total, floor, free = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    n, m = paratope.shape
    base = np.empty(n)
    plain, best, second, scale = 0, -np.inf, -np.inf, 0.0
    for i in range(n):
        acc = 0.0
        mag = 0.0
        for p in range(m):
            v = y[p] + 0.0  # a bool flag or a number, as float
            if not math.isfinite(v):
                return -1, -1, -1
            t = paratope[i, p] * v
            acc += t
            mag += abs(t)
        base[i] = b * acc - k2 + bias[i]
        scale = max(scale, mag)
        if acc > best:
            plain, best, second = i, acc, best
        elif acc > second:
            second = acc
    # two orders of summing m products differ by at most ~2(m+1) units in the last place of the magnitudes' sum
    if best - second <= 4.0 * (m + 1) * 2.0**-52 * scale:
        plain = -2
    out[:] = _integrate(c, base, wb, h, steps, c_min, c_total, floor, free, True)
    alone = _integrate(c, base, wb, h, steps, c_min, c_total, floor, free, False)
    return int(np.argmax(out)), int(np.argmax(alone)), plain

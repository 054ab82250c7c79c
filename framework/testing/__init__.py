"""Checks that ship with the package (as ``pettingzoo.test`` does), for plugin and command authors.

- Conformance (:mod:`.conformance`): does an arbiter or scenario keep its contract?

      from immunav.framework.testing import check_arbiter, check_scenario

      def test_my_arbiter():
          check_arbiter(MyArbiter, plugin_id="my-arbiter-v0")

- Fuzzing (needs ``hypothesis``): every registered ``immunav`` command (:mod:`.fuzzing`, :mod:`.strategies`)
  and every loader behind them (:mod:`.fuzz_loaders`) given whatever can be typed or read, under
  :func:`~immunav.framework.runner.limits.work_limits`.

This package sits above the command line (it runs it); nothing in the framework imports it.
"""

from __future__ import annotations

from .conformance import ConformanceError, check_arbiter, check_scenario

__all__ = ["ConformanceError", "check_arbiter", "check_scenario"]

"""What keeps a node up: a guard around every callback, and warnings throttled per cause.

A node must survive anything anyone on its domain sends. Inputs a node can check are checked
where they arrive and dropped with a warning (:meth:`FaultLog.warn`); an exception nobody
expected is a bug, and :meth:`FaultLog.guard` turns it into one logged error with its
traceback, drops that one input and keeps the node running. Tests must still see such bugs:
every caught exception is also appended to :data:`CAUGHT`, which the test suite checks after
each test.

Warnings are throttled per cause (the topic and field, say), not per node: a second, different
fault within the throttle interval is still logged.
"""

from __future__ import annotations

import functools
import math
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

WARN_EVERY_S = 2.0
"""Shortest interval between two log lines of the same cause."""
CAUGHT: list[tuple[str, BaseException]] = []
"""Every exception a guard caught in this process: (callback name, exception)."""


def readable(value: Any) -> str:
    """A number or array as a log line can show it: 4 significant digits, no 308-digit
    floats (1e+308, not 100000000…)."""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value)) if abs(int(value)) < 10**9 else f"{float(value):.4g}"
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.4g}" if math.isfinite(value) else str(float(value))
    if isinstance(value, np.ndarray) or (isinstance(value, Iterable)
                                         and not isinstance(value, (str, bytes))):
        items = list(np.asarray(value, dtype=object).reshape(-1)) if isinstance(
            value, np.ndarray) else list(value)
        shown = ", ".join(readable(v) for v in items[:8])
        return f"[{shown}{', …' if len(items) > 8 else ''}]"
    return str(value)


class FaultLog:
    """A node's faults: warnings throttled per cause, counters, the last fault, and the guard
    its callbacks run in. ``logger`` is an rclpy logger (anything with warning/error)."""

    def __init__(self, logger: Any, every_s: float = WARN_EVERY_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._logger = logger
        self._every_s = every_s
        self._clock = clock
        self._last_logged: dict[str, float] = {}
        self.counts: Counter[str] = Counter()
        """How often each cause occurred (logged or not)."""
        self.errors = 0
        """Unexpected exceptions caught by :meth:`guard`."""
        self.last_fault: str | None = None
        self.last_warning_at = -math.inf
        """When (``clock()``) the last input was dropped or warned about."""
        self.last_error_at = -math.inf
        """When (``clock()``) the guard last caught an unexpected exception."""

    @property
    def dropped(self) -> int:
        """Inputs dropped so far, over all causes."""
        return sum(self.counts.values())

    def warn(self, cause: str, text: str) -> None:
        """Count ``cause`` and log ``text`` unless the same cause was logged just before."""
        self.counts[cause] += 1
        self.last_fault = text
        now = self._clock()
        self.last_warning_at = now
        last = self._last_logged.get(cause)
        if last is not None and now - last < self._every_s:
            return
        self._last_logged[cause] = now
        repeats = self.counts[cause]
        suffix = f" ({repeats} times so far)" if repeats > 1 else ""
        self._logger.warning(text + suffix)

    def guard(self, name: str, callback: Callable[..., Any]) -> Callable[..., Any]:
        """``callback`` that logs an unexpected exception (with its traceback) instead of
        raising it, so one bad input cannot take the node down. A service callback (called
        with request and response) then answers ``success = False`` with the reason."""

        @functools.wraps(callback)
        def guarded(*args: Any) -> Any:
            try:
                return callback(*args)
            except Exception as exc:  # the guard exists to catch everything
                self.errors += 1
                self.last_fault = f"{name}: {type(exc).__name__}: {exc}"
                self.last_error_at = self._clock()
                CAUGHT.append((name, exc))
                self._logger.error(f"{name}: unexpected {type(exc).__name__}: {exc}; the input "
                                   f"was dropped and the node keeps running\n"
                                   f"{traceback.format_exc()}")
                if len(args) == 2 and hasattr(args[1], "success"):
                    response = args[1]
                    response.success = False
                    response.message = f"internal error: {type(exc).__name__}: {exc}"
                    return response
                return None

        return guarded

    def status(self, recent_s: float = 10.0) -> tuple[str, str]:
        """The node's health as (level, message), level OK, WARN or ERROR: ERROR after an
        unexpected exception within ``recent_s``, WARN after a dropped input within it."""
        now = self._clock()
        if now - self.last_error_at <= recent_s:
            return "ERROR", self.last_fault or "unexpected error"
        if now - self.last_warning_at <= recent_s:
            return "WARN", self.last_fault or "input dropped"
        return "OK", "running"

    def values(self, most: int = 10) -> dict[str, str]:
        """The counters as strings: dropped inputs, unexpected errors, the last fault and the
        most frequent causes."""
        out = {"dropped": str(self.dropped), "errors": str(self.errors),
               "last_fault": self.last_fault or ""}
        for cause, count in self.counts.most_common(most):
            out[f"dropped {cause}"] = str(count)
        return out

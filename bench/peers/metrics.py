"""What bench/peers measures on one run's episode log, with numpy only (no SB3, no torch).

A run is a sequence of episodes, each with its length in environment steps and whether it
touched the target. The same functions score the kernel learner and the deep learners, so a
difference in the table is a difference in the learners, not in the bookkeeping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

SUCCESS_WINDOW = 10
"""Episodes in the rolling success rate."""
SUCCESS_THRESHOLD = 0.9
"""The rolling success rate a learner must reach ("90 % success")."""
FINAL_EPISODES = 10
"""The last episodes of a run whose successful paths give its final path length."""


@dataclass
class EpisodeLog:
    """One run's episodes, in order: their lengths (env steps) and which touched the target."""

    steps: list[int] = field(default_factory=list)
    reached: list[bool] = field(default_factory=list)

    def add(self, steps: int, reached: bool) -> None:
        if steps < 1:
            raise ValueError(f"an episode has at least one step, got {steps}")
        self.steps.append(int(steps))
        self.reached.append(bool(reached))

    def __len__(self) -> int:
        return len(self.steps)

    @property
    def env_steps(self) -> int:
        return int(sum(self.steps))


def rolling_success(reached: Sequence[bool], window: int = SUCCESS_WINDOW) -> np.ndarray:
    """The success rate over the last ``window`` episodes after each episode; over the
    episodes so far while fewer than ``window`` have run (for plotting)."""
    hits = np.asarray(reached, dtype=float)
    if window < 1:
        raise ValueError(f"window must be at least 1, got {window}")
    totals = np.cumsum(hits)
    before = np.concatenate([np.zeros(window), totals])[: hits.size]
    counts = np.minimum(np.arange(1, hits.size + 1), window)
    return (totals - before) / counts


def episodes_to_success(reached: Sequence[bool], window: int = SUCCESS_WINDOW,
                        threshold: float = SUCCESS_THRESHOLD) -> int | None:
    """The first episode (1-based) that completes a full window of ``window`` episodes with
    a success rate of at least ``threshold``; None if no window does ("never")."""
    hits = np.asarray(reached, dtype=float)
    if hits.size < window:
        return None
    totals = np.convolve(hits, np.ones(window), mode="valid")
    good = np.flatnonzero(totals >= threshold * window - 1e-9)
    return int(good[0]) + window if good.size else None


def env_steps_to_episode(steps: Sequence[int], episode: int | None) -> int | None:
    """Environment steps spent up to and including ``episode`` (1-based); None stays None."""
    if episode is None:
        return None
    if not 1 <= episode <= len(steps):
        raise ValueError(f"episode {episode} is not in a log of {len(steps)} episodes")
    return int(np.sum(np.asarray(steps[:episode], dtype=np.int64)))


def final_path_ratio(log: EpisodeLog, optimal_steps: float,
                     last: int = FINAL_EPISODES) -> float | None:
    """Mean length of the successful episodes among the last ``last``, over the shortest
    path (``optimal_steps``); None if none of them succeeded (a failed episode's length is
    the time limit, not a path)."""
    if optimal_steps <= 0:
        raise ValueError(f"optimal_steps must be positive, got {optimal_steps}")
    steps = np.asarray(log.steps[-last:], dtype=float)
    reached = np.asarray(log.reached[-last:], dtype=bool)
    if not reached.any():
        return None
    return float(steps[reached].mean()) / optimal_steps


def median_or_none(values: Sequence[float | int | None]) -> float | None:
    """The median of the values that are not None; None if there are none."""
    known = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    return float(np.median(known)) if known else None


def padded(rows: Sequence[Sequence[float]], length: int | None = None) -> np.ndarray:
    """Runs of unequal length as one (runs, length) array, NaN after a run's end (a run
    stopped by its step budget has fewer episodes than the others)."""
    length = max((len(r) for r in rows), default=0) if length is None else length
    out = np.full((len(rows), length), np.nan)
    for i, row in enumerate(rows):
        values = np.asarray(row, dtype=float)[:length]
        out[i, : values.size] = values
    return out

"""Continuous action formation: eqs. 2–4, motor noise and the random retry at constraints.

Random numbers come from :class:`NormalStreams`, one private stream per learner, so a learner's
run depends only on its own seed and never on which other learners share its batch.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from reach_rl_ros.config import ActionConfig


class LearnerStream(NamedTuple):
    """One learner's normal stream as :class:`NormalStreams` keeps it (no copies).

    The stream's invariant: the learner's next vector is ``buffer[position]``; once a draw
    uses the last row, ``buffer`` is refilled at once as ``generator.standard_normal(
    buffer.shape)`` (row by row) and the position returns to 0, so ``0 <= position <
    len(buffer)`` always holds between draws.
    """

    generator: np.random.Generator
    """The learner's own Generator (its state advances with every refill)."""
    buffer: np.ndarray
    """(block, dims) float, writable: the current block of standard normal vectors."""
    position: int
    """The row of ``buffer`` the next draw returns: a copy; set it with
    :meth:`NormalStreams.set_position`."""


class NormalStreams:
    """Per-learner buffers of standard normal vectors, refilled from each learner's Generator."""

    def __init__(self, rngs: list[np.random.Generator], dims: int, block: int = 512) -> None:
        self._rngs = rngs
        self._dims = dims
        self._block = block
        self._buffer = np.stack([rng.standard_normal((block, dims)) for rng in rngs])
        self._next = np.zeros(len(rngs), dtype=np.int64)

    def draw(self, learners: np.ndarray) -> np.ndarray:
        """One normal vector (dims,) for each learner in ``learners`` (no repeats)."""
        out = self._buffer[learners, self._next[learners]]
        self._next[learners] += 1
        exhausted = learners[self._next[learners] == self._block]
        for b in exhausted:
            self._buffer[b] = self._rngs[b].standard_normal((self._block, self._dims))
            self._next[b] = 0
        return out

    def draw_pair(self, learners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Two consecutive draws, exactly as ``draw(learners)`` twice, in fewer numpy calls."""
        position = self._next.take(learners)
        if position.size == 0 or position.max() >= self._block - 1:
            return self.draw(learners), self.draw(learners)  # a refill between the two
        flat = self._buffer.reshape(-1, self._dims)
        at = learners * self._block + position
        first, second = flat.take(at, axis=0), flat.take(at + 1, axis=0)
        position += 2
        self._next[learners] = position
        exhausted = position == self._block
        if exhausted.any():
            for b in learners[exhausted].tolist():
                self._buffer[b] = self._rngs[b].standard_normal((self._block, self._dims))
                self._next[b] = 0
        return first, second

    @property
    def block(self) -> int:
        """Vectors per buffer: a learner's Generator is drawn from once per ``block`` draws."""
        return self._block

    def learner_stream(self, learner: int) -> LearnerStream:
        """One learner's Generator, buffer (a writable view) and read position.

        This is the door for an engine port (such as the compiled trial loop) that draws a
        learner's vectors itself instead of through :meth:`draw` and :meth:`draw_pair`: it
        reads from the buffer and refills it in place, keeping the invariant stated in
        :class:`LearnerStream`, then hands the new position back with :meth:`set_position`, so the
        stream continues exactly where the numpy loop's draws would have left it. The numpy
        loop does not use this; its hot paths stay as they are.
        """
        if not 0 <= learner < len(self._rngs):
            raise IndexError(f"learner {learner} out of range 0..{len(self._rngs) - 1}")
        return LearnerStream(self._rngs[learner], self._buffer[learner],
                             int(self._next[learner]))

    def set_position(self, learner: int, position: int) -> None:
        """Set where the learner's next draw reads, after a port drew from
        :meth:`learner_stream` itself (``0 <= position < block``, as after any draw)."""
        if not 0 <= position < self._block:
            raise ValueError(f"position must be in 0..{self._block - 1}, got {position}")
        self._next[learner] = position


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    norms = np.sqrt(np.einsum("nd,nd->n", vectors, vectors))
    return vectors / np.maximum(norms, 1e-300)[:, None]


def action_deltas(q: np.ndarray) -> np.ndarray:
    """Eq. 2: Δ_j = Q_j(s, increase) − Q_j(s, decrease), for q of shape (n, dims, 2) or flat
    (n, 2·dims) with column 2j = increase and 2j + 1 = decrease of angle j."""
    if q.ndim == 3:
        return q[..., 0] - q[..., 1]
    return q[:, 0::2] - q[:, 1::2]


def normalised_steps(deltas: np.ndarray, step_length: float, fallback: np.ndarray,
                     counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3: direction sign(Δ), amplitude |Δ|/‖Δ‖, scaled to ``step_length``.

    Where Δ is all zero (nothing learned yet, or no kernel active) the direction is the
    ``fallback`` (random) vector instead. Returns the steps and the mask of fallbacks.
    """
    norms = np.sqrt(np.einsum("nd,nd->n", deltas, deltas))
    explore = (norms <= 0.0) | (counts <= 0)
    if not np.count_nonzero(explore):  # the common case, without the fallback's work
        return step_length * (deltas / norms[:, None]), explore
    safe = np.where(explore, 1.0, norms)
    direction = np.where(explore[:, None], unit_rows(fallback), deltas / safe[:, None])
    return step_length * direction, explore


def step_toward(state: np.ndarray, goal: np.ndarray, step_length: float) -> np.ndarray:
    """A straight step from ``state`` toward ``goal``: the step length, or what is left (a
    coach's step toward its posture)."""
    left = np.asarray(goal, dtype=float) - np.asarray(state, dtype=float)
    norm = float(np.linalg.norm(left))
    return left if norm <= step_length else left * (step_length / norm)


def smooth(current: np.ndarray, previous: np.ndarray, c: float) -> np.ndarray:
    """Eq. 4: Δ_final = c·Δ_current + (1 − c)·Δ_previous."""
    return c * current + (1.0 - c) * previous


@functools.cache
def mean_normal_norm(dims: int) -> float:
    """E‖N(0, I_d)‖ = √2·Γ((d+1)/2)/Γ(d/2): 1.2533 for d = 2, 1.8800 for d = 4."""
    return math.sqrt(2.0) * math.exp(math.lgamma((dims + 1) / 2) - math.lgamma(dims / 2))


def motor_noise(steps: np.ndarray, normals: np.ndarray, config: ActionConfig) -> np.ndarray:
    """≈ noise_fraction of the movement amplitude, added to each step."""
    if config.noise_fraction == 0.0:
        return np.zeros_like(steps)
    if config.noise_model == "per_component":
        return config.noise_fraction * np.abs(steps) * normals
    dims = steps.shape[1]
    norms = np.sqrt(np.einsum("nd,nd->n", steps, steps))
    mean_norm = mean_normal_norm(dims)
    return (config.noise_fraction * norms / mean_norm)[:, None] * normals


def random_steps(states: np.ndarray, learners: np.ndarray, streams: NormalStreams,
                 step_length: float) -> np.ndarray:
    """The paper's retry at a constraint: a step of ``step_length`` in a random direction."""
    return states + step_length * unit_rows(streams.draw(learners))


def retry_inside(states: np.ndarray, proposals: np.ndarray, low: np.ndarray, high: np.ndarray,
                 learners: np.ndarray, streams: NormalStreams, step_length: float,
                 max_retries: int,
                 feasible: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Replace proposals outside [low, high] (or, given ``feasible(postures, origins)``, ones
    it rejects, such as postures beyond a robot's joint limits) by random steps from the
    state until allowed.

    Returns the accepted postures and, per row, the number of retries it needed. A row that
    exhausts ``max_retries`` stays where it was (a zero step), which is always allowed.
    """
    result = proposals.copy()
    retries = np.zeros(len(states), dtype=np.int64)
    outside = _rejected(result, states, low, high, feasible)
    attempt = 0
    while outside.any():
        rows = np.flatnonzero(outside)
        if attempt >= max_retries:
            result[rows] = states[rows]
            break
        result[rows] = random_steps(states[rows], learners[rows], streams, step_length)
        retries[rows] += 1
        outside[rows] = _rejected(result[rows], states[rows], low, high, feasible)
        attempt += 1
    return result, retries


def _rejected(postures: np.ndarray, origins: np.ndarray, low: np.ndarray, high: np.ndarray,
              feasible: Callable[[np.ndarray, np.ndarray], np.ndarray] | None) -> np.ndarray:
    outside = np.any((postures < low) | (postures > high), axis=1)
    if feasible is not None and not outside.all():
        inside = np.flatnonzero(~outside)
        outside[inside] = ~feasible(postures[inside], origins[inside])
    return outside

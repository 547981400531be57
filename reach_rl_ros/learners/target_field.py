"""A field over posture and target: what is learned for some targets carries to others.

The paper's learner has receptive fields over the four arm parameters and learns one target;
for a new target the package starts from zero (weights per target, :class:`ReachingAgent`).
Here the kernels live in the space of (the arm parameters, the target's three coordinates).
For one target, the kernels that reach it form an ordinary posture layout
(:func:`~reach_rl_ros.core.kernels.slice_layout`), which an ordinary :class:`ReachingAgent`
learns with, step for step the paper's rule; its learning goes back into the field, where a
nearby target's slice shares many of the same kernels. The memory is the field's, set by its
kernel count, however many targets it has seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach_rl_ros.config import (
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.kernels import KernelLayout, slice_layout
from reach_rl_ros.learners.agent import ReachingAgent

TARGET_DIMS = 3
"""A target is a point in the base frame (metres)."""


@dataclass(frozen=True)
class TargetBox:
    """Where targets may be (metres, per axis), mapped onto the field's [0, space_size]³."""

    low: np.ndarray
    high: np.ndarray

    def __post_init__(self) -> None:
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        if low.shape != (TARGET_DIMS,) or high.shape != (TARGET_DIMS,) or not (
                np.isfinite(low).all() and np.isfinite(high).all() and np.all(high > low)):
            raise ValueError(f"a target box needs 3 finite low < high values, got {low}, {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def to_units(self, target: np.ndarray, space_size: float) -> np.ndarray:
        """Kernel units of a target (outside the box it lies outside the cube, where fewer
        kernels reach: such a target is learned, but with less help from the others)."""
        t = np.asarray(target, dtype=float).reshape(TARGET_DIMS)
        return (t - self.low) / (self.high - self.low) * space_size


@dataclass
class SlicedAgent:
    """A :class:`ReachingAgent` over one target's slice, and which kernels of the field it has."""

    agent: ReachingAgent
    ids: np.ndarray


class TargetField:
    """Kernels over (posture, target) and their weights; an agent per target from its slice."""

    def __init__(self, kernels: KernelConfig, dims: int, box: TargetBox,
                 rng: np.random.Generator) -> None:
        self.kernels = kernels
        self.dims = dims
        self.box = box
        self.layout = KernelLayout.sample(kernels, dims + TARGET_DIMS, rng)
        self.weights = np.zeros((kernels.count, dims, 2))
        """θ of every kernel, as :meth:`ReachingAgent.weights` lays out one learner's."""

    @property
    def memory_bytes(self) -> int:
        """The field's arrays: centres, radii and weights (fixed by the kernel count)."""
        return int(self.layout.centers.nbytes + self.layout.radii.nbytes + self.weights.nbytes)

    def agent_for(self, target: np.ndarray, seed: int | tuple[int, ...], action: ActionConfig,
                  learning: LearningConfig, reward: RewardConfig, path_limit: PathLimitConfig,
                  low: np.ndarray, high: np.ndarray,
                  touch_distance: float | None = None) -> SlicedAgent:
        """An agent for ``target`` (metres) that starts from what the field holds there.
        ValueError if no kernel of the field reaches the target."""
        units = self.box.to_units(target, self.kernels.space_size)
        layout, ids = slice_layout(self.layout, units)
        if ids.size == 0:
            raise ValueError(f"no kernel of the field reaches target {np.asarray(target)} "
                             f"(units {units}): it is far outside the target box")
        agent = ReachingAgent(seed, self.dims, self.kernels, action, learning, reward,
                              path_limit, low, high, touch_distance=touch_distance,
                              layout=layout)  # the agent takes the slice's kernel count
        agent.q.set_learner_weights(0, self.weights[ids])
        return SlicedAgent(agent, ids)

    def keep(self, sliced: SlicedAgent) -> None:
        """Write the agent's committed learning back into the field (a trial under way, or
        one undone, leaves nothing)."""
        self.weights[sliced.ids] = sliced.agent.q.committed_weights(0)

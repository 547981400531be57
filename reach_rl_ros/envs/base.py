"""The interface every environment offers to the learning loop (kernel-space units throughout)."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Environment(Protocol):
    """A reaching task in the learner's own space of ``dims`` parameters."""

    dims: int
    low: np.ndarray
    """Lower constraint per parameter (kernel units); leaving [low, high] triggers a retry."""
    high: np.ndarray
    start: np.ndarray
    """The start posture (kernel units)."""

    def hand(self, states: np.ndarray) -> np.ndarray:
        """Hand positions (n, 3) of postures (n, dims)."""
        ...

    def measure(self, states: np.ndarray, previous_hands: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hands (n, 3), distances to the target centre (n,), and whether the step from the
        previous hands touched the target (n,), for the postures reached (n, dims)."""
        ...


class ConstrainedEnvironment(Environment, Protocol):
    """An environment whose allowed postures are a subset of the box [low, high]."""

    def feasible(self, states: np.ndarray, origins: np.ndarray) -> np.ndarray:
        """Whether each posture (n, dims), reached by a move from ``origins``, is allowed;
        rejected moves are retried."""
        ...

    def limit_punishment(self, states: np.ndarray) -> np.ndarray:
        """A punishment (n,) shared by all units, on top of the per-border one."""
        ...

"""The coaching report's 2-D arena: an agent navigating a 10000 × 10000 square to a goal square.

The posture is the position itself (two dimensions, kernel units); "the hand" is that position
scaled to lengths (``units_per_length``, default 2500, so the arena is 4.0 wide like the paper's
reaching space) with z = 0. The target is the goal square: touched when the position is
inside it. Distances for the rewards are from the square's centre.
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config import ArenaConfig


class Arena2D:
    dims = 2

    def __init__(self, config: ArenaConfig) -> None:
        self.config = config
        self.low = np.zeros(2)
        self.high = np.full(2, 10000.0)
        self.start = np.asarray(config.start, dtype=float)
        self._centre = np.asarray(config.goal_centre, dtype=float)
        self._half = config.goal_side / 2.0
        self._scale = config.units_per_length
        self.target = np.array([*(self._centre / self._scale), 0.0])
        self.radius = self._half / self._scale  # the inscribed circle (for reports only)

    def hand(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=float)
        out = np.zeros((*s.shape[:-1], 3))
        out[..., :2] = s / self._scale
        return out

    def distance(self, states: np.ndarray) -> np.ndarray:
        diff = self.hand(states) - self.target
        return np.sqrt(np.einsum("...d,...d->...", diff, diff))

    def inside_goal(self, states: np.ndarray) -> np.ndarray:
        s = np.asarray(states, dtype=float)
        return np.all(np.abs(s - self._centre) <= self._half, axis=-1)

    def measure(self, states: np.ndarray, previous_hands: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        hands = self.hand(states)
        diff = hands - self.target
        return hands, np.sqrt(np.einsum("nd,nd->n", diff, diff)), self.inside_goal(states)

    def nearest_goal_point(self) -> np.ndarray:
        """The point of the goal square nearest to the start (units)."""
        return np.clip(self.start, self._centre - self._half, self._centre + self._half)

    def shortest_distance(self) -> float:
        """Straight-line distance (units) from the start to the nearest point of the goal."""
        return float(np.linalg.norm(self.nearest_goal_point() - self.start))

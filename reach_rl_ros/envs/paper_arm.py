"""The paper's abstract arm: two unit segments, each with its own absolute azimuth/elevation.

A posture is s = (α1, φ1, α2, φ2), each 0–360° mapped onto 0–10000 units. Segment i points
along u(α, φ) = (cos φ cos α, cos φ sin α, sin φ), so the hand reaches a ball of radius 2,
whose bounding cube is the paper's 4.0³ reaching space (see docs/DECISIONS.md).
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config import UNITS_PER_TURN, PaperArmConfig

RAD_PER_UNIT = 2.0 * np.pi / UNITS_PER_TURN


def segment_direction(azimuth: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Unit vectors (n, 3) for azimuth/elevation in radians."""
    ce = np.cos(elevation)
    out = np.empty((*np.shape(azimuth), 3))
    out[..., 0] = ce * np.cos(azimuth)
    out[..., 1] = ce * np.sin(azimuth)
    out[..., 2] = np.sin(elevation)
    return out


class PaperArm:
    """Two-segment, four-angle arm reaching for a sphere."""

    dims = 4

    def __init__(self, config: PaperArmConfig) -> None:
        self.config = config
        self.low = np.zeros(4)
        self.high = np.full(4, UNITS_PER_TURN)
        self.start = np.asarray(config.start_units, dtype=float)
        self.target = np.asarray(config.target, dtype=float)
        self.radius = float(config.target_radius)
        self.lengths = np.asarray(config.segment_lengths, dtype=float)

    def hand(self, states: np.ndarray) -> np.ndarray:
        a = np.asarray(states, dtype=float) * RAD_PER_UNIT
        # Both segments in one set of calls: (..., segment, azimuth/elevation).
        pairs = a.reshape(*a.shape[:-1], 2, 2)
        both = segment_direction(pairs[..., 0], pairs[..., 1])
        return self.lengths[0] * both[..., 0, :] + self.lengths[1] * both[..., 1, :]

    def elbow(self, states: np.ndarray) -> np.ndarray:
        a = np.asarray(states, dtype=float) * RAD_PER_UNIT
        return self.lengths[0] * segment_direction(a[..., 0], a[..., 1])

    def distance(self, states: np.ndarray) -> np.ndarray:
        diff = self.hand(states) - self.target
        return np.sqrt(np.einsum("...d,...d->...", diff, diff))

    def measure(self, states: np.ndarray, previous_hands: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return measure_sphere(self.hand(states), previous_hands, self.target, self.radius,
                              self.config.touch_detection)


def measure_sphere(hands: np.ndarray, previous_hands: np.ndarray, target: np.ndarray,
                   radius: float, touch_detection: str
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hands, their distances to a target sphere's centre, and touch: the end point inside
    (``endpoint``) or the straight hand path from the previous hands crossing it (``swept``)."""
    diff = hands - target
    d2 = np.einsum("nd,nd->n", diff, diff)
    if touch_detection == "endpoint":
        touched = d2 <= radius**2
    else:
        touched = segment_touches_sphere(previous_hands, hands, target, radius)
    return hands, np.sqrt(d2), touched


def segment_touches_sphere(begin: np.ndarray, end: np.ndarray, centre: np.ndarray,
                           radius: float) -> np.ndarray:
    """Whether the straight segments begin→end (n, 3) come within ``radius`` of ``centre``."""
    path = end - begin
    length2 = np.einsum("nd,nd->n", path, path)
    t = np.einsum("nd,nd->n", centre - begin, path) / np.maximum(length2, 1e-300)
    t = np.clip(t, 0.0, 1.0)
    closest = begin + t[:, None] * path - centre
    return np.einsum("nd,nd->n", closest, closest) <= radius**2

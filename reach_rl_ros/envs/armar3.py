"""The ARMAR-III arm as a learning environment: the paper's learner in Soechting–Flanders space.

A posture is the four arm parameters (θ, η, β, α), each mapped from its configured degree
bounds onto 0–10000 kernel units. The hand is the TCP, from inverse kinematics of those
parameters (shoulder and elbow joints; forearm roll and wrist held) and forward kinematics.
Parameters that no posture inside the joint limits realises are constraints, handled as the
paper handles its 0–360° borders: the move is retried in a random direction.

The IK of a move is warm-started from the joints of the posture it starts from (a few
iterations), and falls back to the solver's structured global seeds, so whether a posture is
reachable does not depend on the path. Nor, in practice, does the hand: the elbow and wrist
points fix the upper-arm rotation for a given elbow angle, and a second elbow angle for the
same points exists only near the straight arm. Pinocchio is imported only when an
environment is built.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach_rl_ros.config import Armar3Config, ConfigError
from reach_rl_ros.envs.paper_arm import measure_sphere

CACHE_LIMIT = 200_000
"""Solved postures kept (a learner revisits the start and its first steps every trial)."""


class Armar3Arm:
    """Reaching for a sphere with one arm of urdf/armar3.urdf."""

    dims = 4

    def __init__(self, config: Armar3Config) -> None:
        from reach_rl_ros.robot.kinematics import ArmKinematics  # Pinocchio only here

        self.config = config
        if config.urdf:
            urdf: Any = config.urdf
        else:
            from reach_rl_ros.robot.armar3_urdf import build_urdf

            urdf = build_urdf()
        self.kinematics = ArmKinematics(urdf, config.kinematics())
        self.low = np.zeros(4)
        self.high = np.full(4, 10000.0)
        self.start = config.to_units(config.start_deg)
        self.target = np.asarray(config.target, dtype=float)
        self.radius = float(config.target_radius)
        self._cache: dict[bytes, tuple[np.ndarray, bool, float, np.ndarray]] = {}
        start = self.kinematics.solve(np.radians(config.start_deg))
        if not start.reachable:
            raise ConfigError(f"armar3.start_deg {list(config.start_deg)}: "
                              f"{start.explain()}")
        self.start_joints = start.joints
        span = self.kinematics.upper[:4] - self.kinematics.lower[:4]
        self._limit_zone = config.limit_zone * span

    # -- the posture map ---------------------------------------------------------------------
    def parameters(self, states: np.ndarray) -> np.ndarray:
        """Arm parameters (radians) of kernel-space postures (n, 4)."""
        return np.radians(self.config.to_degrees(states))

    def _resolve(self, state: np.ndarray, origin: np.ndarray | None = None
                 ) -> tuple[np.ndarray, bool, float, np.ndarray]:
        """(TCP, reachable, joint-limit margin in zones, joints) of one posture, solved from
        the joints of ``origin`` when that posture is known, else from the start's."""
        key = state.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        seed = self.start_joints
        if origin is not None:
            known = self._cache.get(origin.tobytes())
            if known is not None and known[1]:
                seed = known[3]
        result = self.kinematics.solve(self.parameters(state), seed=seed)
        tcp = self.kinematics.forward(result.joints).tcp_position
        low, high = self.kinematics.lower[:4], self.kinematics.upper[:4]
        q = result.joints[:4]
        margin = float(np.min(np.minimum(q - low, high - q) / self._limit_zone))
        entry = (tcp, bool(result.reachable), margin, result.joints)
        if len(self._cache) >= CACHE_LIMIT:
            self._cache.clear()
        self._cache[key] = entry
        return entry

    def joints(self, states: np.ndarray) -> np.ndarray:
        """Joint postures (n, 7) the environment uses for kernel-space postures (n, 4)."""
        return np.array([self._resolve(s)[3] for s in np.atleast_2d(states)])

    def feasible(self, states: np.ndarray, origins: np.ndarray | None = None) -> np.ndarray:
        """Whether each posture (n, 4) is realised inside the joint limits."""
        rows = np.atleast_2d(states)
        if origins is None:
            return np.array([self._resolve(s)[1] for s in rows], dtype=bool)
        return np.array([self._resolve(s, o)[1] for s, o in zip(rows, np.atleast_2d(origins))],
                        dtype=bool)

    # -- the Environment interface -----------------------------------------------------------
    def hand(self, states: np.ndarray) -> np.ndarray:
        rows = np.atleast_2d(np.asarray(states, dtype=float))
        return np.array([self._resolve(s)[0] for s in rows]).reshape(*np.shape(states)[:-1], 3)

    def distance(self, states: np.ndarray) -> np.ndarray:
        diff = self.hand(states) - self.target
        return np.sqrt(np.einsum("...d,...d->...", diff, diff))

    def measure(self, states: np.ndarray, previous_hands: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return measure_sphere(self.hand(states), previous_hands, self.target, self.radius,
                              self.config.touch_detection)

    def limit_punishment(self, states: np.ndarray) -> np.ndarray:
        """Shared punishment (n,) rising linearly to ``limit_punishment_max`` at a joint
        limit, from ``limit_zone`` of the joint's range away (0 when switched off)."""
        top = self.config.limit_punishment_max
        rows = np.atleast_2d(states)
        if top == 0.0:
            return np.zeros(len(rows))
        margins = np.array([self._resolve(s)[2] for s in rows])
        return top * np.clip(1.0 - margins, 0.0, 1.0)

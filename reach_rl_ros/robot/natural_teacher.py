"""The natural-posture teacher: straight steps toward the Soechting–Flanders posture.

A human-like coach that needs no earlier learning (the coaching report's teacher for a robot
without one): for a target it fits the regression's posture to a two-segment model of the
robot's arm and steps straight toward it in kernel units. The coach node serves it
(:mod:`reach_rl_ros.node_logic.coach`); ``reach-rl generalize`` measures it leading the arm
on its own (:mod:`reach_rl_ros.experiments.generalize`).
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config.nodes import CoachNodeConfig
from reach_rl_ros.core.actions import step_toward
from reach_rl_ros.robot.sf_params import directions, natural_posture, points_at

SCALES = np.geomspace(0.25, 4.0, 241)
"""Arm scales tried when fitting the natural posture (then refined around the best)."""


class NaturalPostureTeacher:
    """Straight steps toward the Soechting–Flanders posture for the target."""

    def __init__(self, config: CoachNodeConfig) -> None:
        self.config = config
        self.bounds = config.bounds()
        self._axes = np.array([config.lateral_axis, config.forward_axis, config.up_axis])
        self._goal: tuple[tuple[float, ...], np.ndarray] | None = None

    def to_shoulder_frame(self, position: np.ndarray) -> np.ndarray:
        """A base-frame point (m) in the shoulder frame (x lateral, y forward, z up)."""
        return self._axes @ (np.asarray(position, dtype=float)
                             - np.asarray(self.config.shoulder_position))

    def model_hand(self, params: np.ndarray) -> np.ndarray:
        """The hand (shoulder frame, m) of a two-segment arm in posture ``params`` (..., 4)."""
        upper, fore = directions(params)
        return self.config.upper_arm_length * upper + self.config.forearm_length * fore

    def knows(self, target: np.ndarray) -> bool:
        """Whether there is a posture for a base-frame target: not at the shoulder (within
        sf_params.AT_SHOULDER_M), where no direction points at it."""
        return bool(points_at(self.to_shoulder_frame(target)))

    def scale_for(self, target_shoulder: np.ndarray) -> float:
        """The regression scale whose posture brings the modelled hand nearest the target."""
        t = np.asarray(target_shoulder, dtype=float)

        def misses(scales: np.ndarray) -> np.ndarray:
            postures = natural_posture(t, scales)  # one posture per scale (vectorised)
            return np.linalg.norm(self.model_hand(postures) - t, axis=-1)

        best = SCALES[int(np.argmin(misses(SCALES)))]
        fine = best * np.geomspace(0.98, 1.02, 201)
        return float(fine[int(np.argmin(misses(fine)))])

    def posture_deg(self, target: np.ndarray) -> np.ndarray:
        """The natural posture (degrees) for a base-frame target, clipped to the bounds.
        ValueError for a target at the shoulder (see :meth:`knows`)."""
        t = self.to_shoulder_frame(target)
        scale = self.config.posture_scale or self.scale_for(t)
        degrees = np.degrees(natural_posture(t, scale))
        return np.clip(degrees, self.bounds.low_deg, self.bounds.high_deg)

    def step_units(self, state_units: np.ndarray, target: np.ndarray) -> np.ndarray:
        """One step (kernel units) toward the posture: the step length, or what is left."""
        key = tuple(np.asarray(target, dtype=float).tolist())
        if self._goal is None or self._goal[0] != key:
            self._goal = (key, self.bounds.to_units(self.posture_deg(target)))
        return step_toward(state_units, self._goal[1], self.config.step_length)

"""The coach node's logic without ROS: a teacher's step for each new state of the arm.

The coach watches the arm (its four parameters, radians) and the target and answers every new
state with the teacher's step: the direction the teacher would move in, normalised to the
learner's step length (eq. 3), in radians of the four parameters. The learner in ``coached``
mode executes it (smoothing and motor noise are the executing arm's, as for its own steps) and
learns from the difference to its own virtual step (:mod:`reach_rl_ros.learners.agent`).

Two teachers:

* :class:`NaturalPostureTeacher` — steps straight (in kernel units) toward the
  Soechting–Flanders posture for the target: a human-like coach that needs no earlier
  learning. The regression's distances are a human arm's; by default the coach picks the arm
  scale whose posture puts a two-segment model of the robot's arm nearest the target.
  A target at the shoulder has no posture: the coach warns and sends nothing for it.
* :class:`PolicyTeacher` — a policy learned earlier: Q(increase) − Q(decrease) of the weights
  a learner saved for this target (eqs. 1–3), frozen.

numpy only: the coach needs no kinematics library.

Inputs are bounded before use (:mod:`~reach_rl_ros.node_logic.inputs`): :meth:`CoachLoop.set_target`
and :meth:`CoachLoop.on_state` raise :class:`~reach_rl_ros.node_logic.inputs.InputError` (a
ValueError) for values they do not take, and :class:`CoachTopics` does the node's checks of
frames, names and stamps without rclpy.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config.nodes import CoachNodeConfig
from reach_rl_ros.core.actions import action_deltas, normalised_steps
from reach_rl_ros.core.kernels import make_index
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.learners.agent import LEARNER
from reach_rl_ros.learners.weights import (
    read_weights,
    target_key,
    weights_dir_for,
    weights_path,
)
from reach_rl_ros.node_logic import inputs
from reach_rl_ros.node_logic.robust import readable
from reach_rl_ros.robot.natural_teacher import NaturalPostureTeacher
from reach_rl_ros.robot.sf_params import AT_SHOULDER_M


class PolicyTeacher:
    """A learned policy, frozen: the normalised Δ of the weights saved for each target."""

    def __init__(self, path: str | Path, step_length: float, seed: int) -> None:
        data = read_weights(path)
        self.path = data.path
        self.step_length = step_length
        kernels = data.kernel_config()
        self.dims = int(data.meta["dims"])
        rng = np.random.default_rng(seed)
        fire_rng, self._direction_rng = rng.spawn(2)
        self.index = make_index([data.layout()], kernels, [fire_rng])
        self._weights = {key: data.weights[i] for i, key in enumerate(data.targets)}
        self._q = QField(1, kernels.count, self.dims)
        self._loaded: str | None = None

    @property
    def targets(self) -> list[str]:
        return sorted(self._weights)

    def knows(self, key: str) -> bool:
        return key in self._weights

    def step_units(self, state_units: np.ndarray, key: str) -> np.ndarray:
        """The policy's step (kernel units) at a state, for the target named ``key``."""
        if key not in self._weights:
            raise KeyError(f"{self.path} has no policy for {key}; it knows "
                           f"{', '.join(self.targets)}")
        if self._loaded != key:
            self._q.set_learner_weights(0, self._weights[key])
            self._loaded = key
        s = np.asarray(state_units, dtype=float).reshape(1, self.dims)
        active = self.index.active(LEARNER, s)
        q = self._q.q_values(active).reshape(1, self.dims, 2)
        step, _ = normalised_steps(action_deltas(q), self.step_length,
                                   self._direction_rng.standard_normal((1, self.dims)),
                                   active.counts)
        return step[0]


class CoachLoop:
    """The coach node's whole behaviour: targets and states in, teacher steps out.

    ``send_step(step, stamp)`` gets each step (radians) with the stamp of the state it answers
    (whatever :meth:`on_state` was given), so that a learner can tell which state it is for.
    """

    def __init__(self, config: CoachNodeConfig,
                 send_step: Callable[[np.ndarray, Any], None] | None = None,
                 log: Callable[[str, str], None] | None = None,
                 warn: Callable[[str, str], None] | None = None, *,
                 node_name: str = "/coach") -> None:
        """Raises ValueError when the policy source's weights file cannot be used.
        ``warn(cause, text)`` gets the warnings with their cause (default: ``log("warn",
        text)``); ``node_name`` (fully qualified) gives the default weights folder (an empty
        ``weights_dir``)."""
        self._node_name = node_name
        self._send_step = send_step or (lambda step, stamp: None)
        self._log = log or (lambda level, text: None)
        self._warn = warn or (lambda cause, text: self._log("warn", text))
        self.config = config
        self.bounds = config.bounds()
        self.teacher = self._teacher(config)
        self.target: np.ndarray | None = None
        self._coached: np.ndarray | None = None  # the state (radians) last answered
        self._answered_at = -np.inf
        self.commands = 0

    def policy_path(self, config: CoachNodeConfig) -> Path:
        """The policy source's weights file: ``weights_file`` in ``weights_dir`` (ValueError
        for a symlink out of that folder)."""
        return weights_path(weights_dir_for(config.weights_dir, self._node_name),
                            config.weights_file)

    def _teacher(self, config: CoachNodeConfig) -> NaturalPostureTeacher | PolicyTeacher:
        if config.source == "policy":
            return PolicyTeacher(self.policy_path(config), config.step_length, config.seed)
        return NaturalPostureTeacher(config)

    def set_config(self, config: CoachNodeConfig) -> None:
        """New parameters; ValueError (nothing changed) when the new teacher cannot be made."""
        teacher = self._teacher(config)
        self.config, self.teacher, self.bounds = config, teacher, config.bounds()
        self._coached = None  # answer the next state at once
        self._report_gap()

    def set_target(self, position: np.ndarray) -> None:
        """A target (base frame, m); InputError unless 3 finite metres within
        workspace_radius_m."""
        p = inputs.position("target_pose", position, self.config.workspace_radius_m,
                            what="target position")
        changed = self.target is None or not np.array_equal(p, self.target)
        self.target = p
        if changed:
            self._coached = None
            self._report_gap()
            self._check_reach(p)

    def _check_reach(self, target: np.ndarray) -> None:
        cfg = self.config
        reach = cfg.upper_arm_length + cfg.forearm_length
        beyond = inputs.beyond_reach(target, cfg.shoulder_position, reach)
        if beyond > 0:
            self._warn("target_pose.reach",
                       f"target_pose {readable(target)} is unreachable: {readable(beyond)} m "
                       f"beyond the arm's reach (upper_arm_length + forearm_length = "
                       f"{readable(reach)} m around shoulder_position "
                       f"{readable(cfg.shoulder_position)}); coaching toward it anyway")

    def _report_gap(self) -> None:
        """Warn when the teacher has nothing to teach for the current target."""
        teacher = self.teacher
        if self.target is None:
            return
        if isinstance(teacher, PolicyTeacher):
            key = target_key(self.target, self.config.target_resolution)
            if not teacher.knows(key):
                self._warn("target_pose.policy",
                           f"{teacher.path} has no policy for {key} (it knows "
                           f"{', '.join(teacher.targets)}): not coaching this target")
        elif not teacher.knows(self.target):
            self._warn("target_pose.shoulder",
                       f"target {readable(self.target)} is at the shoulder (within "
                       f"{AT_SHOULDER_M:g} m): no natural posture points at it; not "
                       f"coaching this target")

    def on_state(self, radians: np.ndarray, now: float, stamp: Any = None) -> np.ndarray | None:
        """A state of the arm (four parameters, radians; ``stamp`` its message's): the step
        sent for it, if any. InputError for parameters that are not 4 finite radians within
        ±4π, or a stamp that is no time."""
        r = inputs.angles("arm_parameter_states", radians, what="a state")
        stamp = inputs.stamp("arm_parameter_states", stamp, now)
        if self.target is None:
            return None
        new = (self._coached is None or np.max(np.abs(np.degrees(r - self._coached)))
               > self.config.new_state_deg)
        if not new and now - self._answered_at < self.config.republish_s:
            return None
        step = self.step_radians(r)
        if step is None:
            return None
        self._coached, self._answered_at = r, now
        self.commands += 1
        self._send_step(step, stamp)
        return step

    def step_radians(self, radians: np.ndarray) -> np.ndarray | None:
        """The teacher's step (radians) at a state, or None when it has none for the target."""
        assert self.target is not None
        units = self.bounds.to_units(np.degrees(radians))
        teacher = self.teacher
        if isinstance(teacher, PolicyTeacher):
            key = target_key(self.target, self.config.target_resolution)
            if not teacher.knows(key):
                return None
            step = teacher.step_units(units, key)
        else:
            if not teacher.knows(self.target):
                return None
            step = teacher.step_units(units, self.target)
        return np.radians(self.bounds.step_to_degrees(step))


class CoachTopics:
    """The coach node's subscriptions without rclpy: plain message fields in, checked, handed
    to the :class:`CoachLoop`; InputError for a message dropped, nothing else."""

    def __init__(self, loop: CoachLoop) -> None:
        self.loop = loop

    def target_pose(self, frame_id: str, xyz: Sequence[float]) -> None:
        inputs.frame("target_pose", frame_id, self.loop.config.base_frame)
        self.loop.set_target(xyz)

    def arm_parameter_states(self, names: Sequence[str], positions: Sequence[float],
                             stamp: tuple[int, int] | None, now: float) -> np.ndarray | None:
        radians = inputs.parameter_state(names, positions)
        return self.loop.on_state(radians, now, stamp)


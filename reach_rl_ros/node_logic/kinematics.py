"""The kinematics node's logic without ROS: checked joint states in, checked results out.

Every value taken from a message is checked before it reaches Pinocchio, and every fault is
one :meth:`~reach_rl_ros.node_logic.robust.FaultLog.warn` with a cause per topic, field and
problem (``joint_states.position:finite``, ``arm_parameter_command.data:range``, ...):

joint_states
    dropped: a malformed stamp (nanosec >= 10⁹), more than :data:`MAX_JOINT_NAMES` names,
    names and positions of different lengths, an arm joint missing or named twice, a
    non-finite arm joint position, or one beyond ±:data:`JOINT_BOUND_RAD` (no arm is turned
    that far). Other joints of the message are not looked at; stamps are passed through as
    given (stale or future ones too: the node does not order by time).
    clamped, with a warning naming joint, value and limit: an arm joint position beyond its
    URDF limit (within the bound). The clamped posture is what the node uses: its arm
    parameters and hand pose are published, and it seeds the IK.
arm_parameter_command
    dropped: not exactly 4 values, a non-finite one, or one beyond ±:data:`PARAMETER_BOUND_RAD`;
    refused: before any joint state, or when the IK finds no posture inside the limits (the
    command is echoed on arm_parameter_command_refused and the states are republished).

Whatever is published is finite: a joint command lies inside the URDF limits, the arm
parameters and the hand pose come from a posture inside them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reach_rl_ros.config.nodes import KinematicsNodeConfig
from reach_rl_ros.node_logic.inputs import MAX_ANGLE_RAD, values_problem
from reach_rl_ros.node_logic.robust import FaultLog, readable
from reach_rl_ros.robot.joint_motion import InputError, positions_by_name
from reach_rl_ros.robot.kinematics import ArmKinematics
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES
from reach_rl_ros.robot.urdf import urdf_text

STATES_TOPIC = "joint_states"
COMMAND_TOPIC = "arm_parameter_command"
PARAMETER_BOUND_RAD = MAX_ANGLE_RAD
"""Largest |value| of an arm_parameter_command (radians): two turns either way."""
JOINT_BOUND_RAD = MAX_ANGLE_RAD
"""Largest |position| of an arm joint on joint_states (radians or metres): a larger one is not
a posture but a broken sensor or message, and is dropped rather than clamped."""
MAX_JOINT_NAMES = 1024
"""Longest joint_states accepted (a humanoid has a few dozen joints)."""
NANOSECONDS = 1_000_000_000


def quaternion_of(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, w >= 0 (Shepperd's method: stable for any angle)."""
    m = np.asarray(R, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s
    v = np.array(q, dtype=float)
    v /= np.linalg.norm(v)
    if v[3] < 0.0:
        v = -v
    x, y, z, w = v.tolist()
    return x, y, z, w


@dataclass(frozen=True)
class ArmStates:
    """What one joint state gives: arm_parameter_states and hand_pose (finite, checked)."""

    stamp: tuple[int, int]
    parameters: np.ndarray
    """The four arm parameters (radians, yaws unwrapped toward the reference)."""
    tcp_position: np.ndarray
    quaternion: tuple[float, float, float, float]
    """The TCP orientation (x, y, z, w) in the base frame."""


@dataclass(frozen=True)
class CommandOutcome:
    """What one accepted arm_parameter_command gives: a joint command, or a refusal."""

    joints: np.ndarray | None = None
    """forward_position_controller/commands (inside the limits), or None when refused."""
    refused: np.ndarray | None = None
    """The refused parameters, to echo; None when commanded."""


class KinematicsLogic:
    """Checks the kinematics node's inputs and computes its outputs (see the module doc)."""

    def __init__(self, kinematics: ArmKinematics, reference: np.ndarray,
                 faults: FaultLog) -> None:
        self.kinematics = kinematics
        self.reference = np.asarray(reference, dtype=float)
        """Yaw reference (radians, 4 values) of the published arm parameters."""
        self.faults = faults
        self.joints: np.ndarray | None = None
        """The latest accepted arm posture (clamped into the limits): the IK seed."""
        self.latest: ArmStates | None = None

    # -- joint_states ------------------------------------------------------------------------
    def _drop(self, field: str, kind: str, text: str) -> None:
        self.faults.warn(f"{STATES_TOPIC}.{field}:{kind}", f"dropped {STATES_TOPIC}: {text}")

    def on_joint_states(self, names: Sequence[str], positions: Sequence[float],
                        stamp: tuple[int, int]) -> ArmStates | None:
        """The arm states of one joint state, or None when it was dropped (and warned about)."""
        sec, nanosec = int(stamp[0]), int(stamp[1])
        if not 0 <= nanosec < NANOSECONDS:
            self._drop("header.stamp", "nanosec", f"header.stamp.nanosec = {nanosec} is not "
                       f"in [0, {NANOSECONDS})")
            return None
        if len(names) > MAX_JOINT_NAMES:
            self._drop("name", "length", f"{len(names)} names, more than the "
                       f"{MAX_JOINT_NAMES} accepted")
            return None
        kin = self.kinematics
        try:
            q = positions_by_name(names, positions, kin.joint_names)
        except InputError as exc:
            self._drop(exc.field, exc.kind, str(exc))
            return None
        far = [i for i, v in enumerate(q.tolist()) if abs(v) > JOINT_BOUND_RAD]
        if far:
            shown = ", ".join(f"{kin.joint_names[i]} = {readable(q[i])}" for i in far)
            self._drop("position", "range", f"position {shown} is beyond "
                       f"±{readable(JOINT_BOUND_RAD)} (4π rad)")
            return None
        clamped = np.clip(q, kin.lower, kin.upper)
        beyond = np.flatnonzero(clamped != q)
        if beyond.size:
            shown = "; ".join(
                f"{kin.joint_names[i]} = {readable(q[i])} rad is beyond its "
                f"{'upper' if q[i] > kin.upper[i] else 'lower'} limit {readable(clamped[i])}"
                for i in beyond.tolist())
            self.faults.warn(f"{STATES_TOPIC}.position:limits",
                             f"{STATES_TOPIC}: {shown}; clamped to the limit (for the arm "
                             "parameters, the hand pose and the IK seed)")
        state = kin.forward(clamped, reference=self.reference)
        params, tcp = state.parameters, np.asarray(state.tcp_position, dtype=float).copy()
        rotation = np.asarray(state.tcp_rotation, dtype=float)
        if not (np.isfinite(params).all() and np.isfinite(tcp).all()
                and np.isfinite(rotation).all()):
            self._drop("position", "forward", f"the forward kinematics of "
                       f"{readable(clamped)} are not finite")
            return None
        quaternion = quaternion_of(rotation)
        if not all(map(math.isfinite, quaternion)):
            self._drop("position", "forward", f"the hand orientation of {readable(clamped)} "
                       "is not finite")
            return None
        self.joints = clamped
        self.latest = ArmStates((sec, nanosec), np.asarray(params, dtype=float), tcp, quaternion)
        return self.latest

    # -- arm_parameter_command ---------------------------------------------------------------
    def _drop_command(self, kind: str, text: str) -> None:
        self.faults.warn(f"{COMMAND_TOPIC}.data:{kind}", f"dropped {COMMAND_TOPIC}: {text} "
                         f"(expected 4 finite values within ±{readable(PARAMETER_BOUND_RAD)} "
                         f"rad: {', '.join(PARAMETER_NAMES)})")

    def on_command(self, data: Sequence[float]) -> CommandOutcome | None:
        """The joint command or refusal for one arm_parameter_command; None when it was
        dropped (malformed, or no joint state yet: warned about)."""
        values, problem = values_problem(data, PARAMETER_NAMES, PARAMETER_BOUND_RAD,
                                         f"±{readable(PARAMETER_BOUND_RAD)} (4π)")
        if problem is not None:
            self._drop_command(*problem)
            return None
        params = np.array(values)
        if self.joints is None:
            self.faults.warn(f"{COMMAND_TOPIC}:no_joint_states",
                             f"refused {COMMAND_TOPIC}: no joint_states received yet")
            return None
        kin = self.kinematics
        result = kin.solve(params, seed=self.joints)
        joints = result.joints
        valid = bool(np.isfinite(joints).all() and np.all(joints >= kin.lower)
                     and np.all(joints <= kin.upper))
        if result.reachable and valid:
            return CommandOutcome(joints=np.array(joints, dtype=float))
        reason = result.explain() if not result.reachable else "IK left the joint limits"
        self.faults.warn(f"{COMMAND_TOPIC}:not_commanded",
                         f"{COMMAND_TOPIC} {readable(np.degrees(params))}° not commanded: "
                         f"{reason}")
        return CommandOutcome(refused=params)


class NodeArm:
    """The kinematics node's logic on an ideal arm, in-process: a command the node commands is
    reached at once, and every measurement is what the node publishes for the arm's joints
    (the forward kinematics of the joints its IK chose from the measured ones, starting at
    arm_sim's default posture, all joints zero, clamped to the limits).

    So :func:`~reach_rl_ros.node_logic.learner_loop.drive_in_process` driven by it sees what
    the learner sees over DDS: its trials of the any-target demo were the DDS ones on seeds
    0, 8, 12 and 15. The IK's answers depend on its seed within its tolerance, and over
    hundreds of steps the learning carries such differences on, so a reference through the
    environment's IK (seeded by posture) parted from the graph on seeds 0, 8 and 15."""

    def __init__(self, config: KinematicsNodeConfig | None = None) -> None:
        config = KinematicsNodeConfig() if config is None else config
        kinematics = ArmKinematics(urdf_text(config.urdf_path, config.robot_description),
                                   config.arm)
        quiet = logging.getLogger(f"{__name__}.NodeArm")
        quiet.addHandler(logging.NullHandler())
        quiet.propagate = False
        self.faults = FaultLog(quiet)
        """The node's faults (its refusals counted under ``...:not_commanded``)."""
        self.logic = KinematicsLogic(kinematics, np.radians(config.yaw_reference_deg),
                                     self.faults)
        self.joints = np.clip(np.zeros(len(kinematics.joint_names)), kinematics.lower,
                              kinematics.upper)
        self._states = 0

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm parameters (radians) and the hand (m) the node publishes for the joints."""
        self._states += 1
        names = self.logic.kinematics.joint_names
        state = self.logic.on_joint_states(names, self.joints.tolist(), (self._states, 0))
        if state is None:
            raise RuntimeError(f"the kinematics logic dropped the arm's joints {self.joints}")
        return state.parameters.copy(), state.tcp_position.copy()

    def command(self, radians: np.ndarray) -> bool:
        """Whether the node commands these arm parameters (the arm is then there) or refuses
        them (the arm stays)."""
        outcome = self.logic.on_command(np.asarray(radians, dtype=float).tolist())
        if outcome is None or outcome.joints is None:
            return False
        self.joints = outcome.joints
        return True

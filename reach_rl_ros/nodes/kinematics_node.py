"""kinematics: joints ↔ the four arm parameters and the hand pose, for one arm of a URDF.

The only node that knows the robot. From ``joint_states`` (joints looked up by name) it
publishes ``arm_parameter_states`` (sensor_msgs/JointState named after
:data:`reach_rl_ros.robot.sf_params.PARAMETER_NAMES`, radians, the joint state's stamp) and
``hand_pose`` (the TCP in ``base_frame``). An ``arm_parameter_command`` is solved by IK
warm-started from the latest joint state: a reachable one becomes a
``forward_position_controller/commands`` message (the 7 ``joints``: solved shoulder and elbow,
held forearm and wrist); an unreachable one commands nothing, is logged with the reason, is
echoed on ``arm_parameter_command_refused``, and the current arm_parameter_states are
republished at once, so that a waiting learner knows at once that the arm will not move.

    python -m reach_rl_ros.nodes.kinematics_node --ros-args --params-file config/kinematics.yaml
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from reach_rl_ros.config.nodes import KinematicsNodeConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.nodes import STATE_QOS, run
from reach_rl_ros.nodes.parameters import ConfigParameters
from reach_rl_ros.robot.joint_motion import positions_by_name
from reach_rl_ros.robot.kinematics import ArmKinematics
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES
from reach_rl_ros.robot.urdf import urdf_text

NAME = "kinematics"
COMMAND_TOPIC = "forward_position_controller/commands"
REFUSED_TOPIC = "arm_parameter_command_refused"
"""Echo of every refused arm_parameter_command, so a learner can retry at once."""
WARN_EVERY_S = 2.0
"""Throttle of the warnings about dropped messages and unreachable commands."""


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


class KinematicsNode(Node):
    """Forward kinematics of every joint state, inverse kinematics of every command."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)
        self._checked: tuple[object, ArmKinematics] | None = None
        self.params = ConfigParameters(self, KinematicsNodeConfig(), check=self._check,
                                       on_change=self._on_change)
        cfg = self.params.config
        try:
            self._urdf = urdf_text(cfg.urdf_path, cfg.robot_description)
            self.kinematics = ArmKinematics(self._urdf, cfg.arm)
        except (ConfigError, ValueError) as exc:
            self.params.fail(f"kinematics cannot start: {exc}")
        self._reference = np.radians(cfg.yaw_reference_deg)
        self._joints: np.ndarray | None = None
        self._states: JointState | None = None
        self._states_pub = self.create_publisher(JointState, "arm_parameter_states", STATE_QOS)
        self._pose_pub = self.create_publisher(PoseStamped, "hand_pose", STATE_QOS)
        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STATE_QOS)
        self._refused_pub = self.create_publisher(Float64MultiArray, REFUSED_TOPIC, STATE_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_states, STATE_QOS)
        self.create_subscription(Float64MultiArray, "arm_parameter_command", self._on_command,
                                 STATE_QOS)
        self.get_logger().info(
            f"arm {', '.join(cfg.arm.joints)}; hand {cfg.arm.tcp_frame} in {cfg.arm.base_frame}")

    # -- parameters --------------------------------------------------------------------------
    def _check(self, cfg: KinematicsNodeConfig) -> None:
        """A changed arm config must still build a model (frames exist, held joints fit)."""
        if cfg.arm != self.kinematics.config:
            self._checked = (cfg.arm, ArmKinematics(self._urdf, cfg.arm))

    def _on_change(self, cfg: KinematicsNodeConfig, changed: frozenset[str]) -> None:
        self._reference = np.radians(cfg.yaw_reference_deg)
        if cfg.arm != self.kinematics.config:
            if self._checked is not None and self._checked[0] == cfg.arm:
                self.kinematics = self._checked[1]
            else:
                self.kinematics = ArmKinematics(self._urdf, cfg.arm)
        self._checked = None

    # -- joints -> parameters ----------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        try:
            q = positions_by_name(msg.name, msg.position, self.kinematics.joint_names)
        except ValueError as exc:
            self.get_logger().warning(f"dropped joint_states: {exc}",
                                      throttle_duration_sec=WARN_EVERY_S)
            return
        state = self.kinematics.forward(q, reference=self._reference)
        self._joints = q
        states = JointState()
        states.header.stamp = msg.header.stamp
        states.name = list(PARAMETER_NAMES)
        states.position = state.parameters.tolist()
        self._states = states
        self._states_pub.publish(states)
        pose = PoseStamped()
        pose.header.stamp = msg.header.stamp
        pose.header.frame_id = self.kinematics.config.base_frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
            state.tcp_position.tolist())
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_of(state.tcp_rotation)
        self._pose_pub.publish(pose)

    # -- parameters -> joints ----------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        params = np.array(msg.data, dtype=float)
        log = self.get_logger()
        if params.shape != (4,) or not np.isfinite(params).all():
            log.warning(f"dropped arm_parameter_command {params.tolist()}: expected 4 finite "
                        f"values ({', '.join(PARAMETER_NAMES)}, radians)",
                        throttle_duration_sec=WARN_EVERY_S)
            return
        if self._joints is None:
            log.warning("refused arm_parameter_command: no joint_states received yet",
                        throttle_duration_sec=WARN_EVERY_S)
            return
        kin = self.kinematics
        result = kin.solve(params, seed=self._joints)
        inside = bool(np.all(result.joints >= kin.lower) and np.all(result.joints <= kin.upper))
        if result.reachable and inside:
            self._command_pub.publish(Float64MultiArray(data=result.joints.tolist()))
            return
        reason = result.explain() if not result.reachable else "IK left the joint limits"
        log.warning(f"arm_parameter_command {np.degrees(params).round(2).tolist()}° not "
                    f"commanded: {reason}", throttle_duration_sec=WARN_EVERY_S)
        self._refused_pub.publish(Float64MultiArray(data=params.tolist()))
        if self._states is not None:
            self._states_pub.publish(self._states)


def main(args: Sequence[str] | None = None) -> int:
    return run(KinematicsNode, args)


if __name__ == "__main__":
    sys.exit(main())

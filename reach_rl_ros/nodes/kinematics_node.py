"""kinematics: joints ↔ the four arm parameters and the hand pose, for one arm of a URDF.

The only node that knows the robot. From ``joint_states`` (joints looked up by name) it
publishes ``arm_parameter_states`` (sensor_msgs/JointState named after
:data:`reach_rl_ros.robot.sf_params.PARAMETER_NAMES`, radians, the joint state's stamp) and
``hand_pose`` (the TCP in ``base_frame``). An ``arm_parameter_command`` is solved by IK
warm-started from the latest joint state: a reachable one becomes a
``forward_position_controller/commands`` message (the 7 ``joints``: solved shoulder and elbow,
held forearm and wrist), sent as a stream of steps at ``command_rate_hz`` that moves no
joint faster than its URDF velocity limit × ``velocity_scale`` for the time since the
previous command (:class:`~reach_rl_ros.node_logic.command_stream.CommandStream`, timed by
the node clock: sim time under ``use_sim_time``); with ``command_interface:
joint_trajectory`` it is one trajectory_msgs/JointTrajectory on
``joint_trajectory_controller/joint_trajectory`` instead, its ``time_from_start`` from the
same limits. An unreachable one commands nothing, is logged with the reason, is
echoed on ``arm_parameter_command_refused``, and the current arm_parameter_states are
republished at once, so that a waiting learner knows at once that the arm will not move. A
command whose goal the arm has reached (the whole stream sent, every joint within
``arrival_tolerance_deg``) is echoed once on ``arm_parameter_command_reached``, after the
states of that joint state and labelled with its stamp (``stamp <sec>.<nanosec>``, as the
coach labels its steps), so a learner takes the whole movement as the step
(:class:`~reach_rl_ros.node_logic.command_stream.ArrivalWatch`).

Inputs are checked before they reach Pinocchio (:mod:`reach_rl_ros.node_logic.kinematics`):
malformed or out-of-range ones are dropped with a warning naming topic, field and bound, arm
joints beyond their URDF limits are clamped (with a warning), and every callback runs in a
guard (:class:`~reach_rl_ros.nodes.guarded.GuardedNode`). :attr:`KinematicsNode.faults` counts
it all.

    python -m reach_rl_ros.nodes.kinematics_node --ros-args --params-file config/kinematics.yaml
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from reach_rl_ros.config.nodes import KinematicsNodeConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.node_logic.command_stream import (
    ArrivalWatch,
    CommandStream,
    checked_limits,
    trajectory_time,
)
from reach_rl_ros.node_logic.inputs import stamp_label
from reach_rl_ros.node_logic.kinematics import KinematicsLogic, quaternion_of
from reach_rl_ros.nodes import DESCRIPTION_QOS, STATE_QOS, header_stamp, run
from reach_rl_ros.nodes.guarded import GuardedNode
from reach_rl_ros.nodes.parameters import ConfigParameters, warn_unknown_parameters
from reach_rl_ros.robot.joint_motion import parse_urdf_joints
from reach_rl_ros.robot.kinematics import ArmKinematics
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES
from reach_rl_ros.robot.urdf import urdf_text

NAME = "kinematics"
COMMAND_TOPIC = "forward_position_controller/commands"
TRAJECTORY_TOPIC = "joint_trajectory_controller/joint_trajectory"
NANOSECONDS = 1_000_000_000
REFUSED_TOPIC = "arm_parameter_command_refused"
"""Echo of every refused arm_parameter_command, so a learner can retry at once."""
REACHED_TOPIC = "arm_parameter_command_reached"
"""Echo of an arm_parameter_command once the arm is at its goal."""
__all__ = ["COMMAND_TOPIC", "NAME", "REACHED_TOPIC", "REFUSED_TOPIC", "TRAJECTORY_TOPIC",
           "KinematicsNode", "main", "quaternion_of"]


class KinematicsNode(GuardedNode):
    """Forward kinematics of every joint state, inverse kinematics of every command."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)  # self.faults: dropped inputs, errors, last fault
        self._checked: tuple[object, ArmKinematics] | None = None
        self.params = ConfigParameters(self, KinematicsNodeConfig(), check=self._check,
                                       on_change=self.faults.guard("parameters",
                                                                   self._on_change))
        warn_unknown_parameters(self, self.params.specs)
        cfg = self.params.config
        try:
            self._urdf = urdf_text(cfg.urdf_path, cfg.robot_description)
            kinematics = ArmKinematics(self._urdf, cfg.arm)
            velocity = {j.name: j.velocity for j in parse_urdf_joints(self._urdf)}
            limits = checked_limits([velocity.get(n, float("nan")) for n in cfg.arm.joints],
                                    cfg.arm.joints)
        except (ConfigError, ValueError) as exc:
            self.params.fail(f"kinematics cannot start: {exc}")
        self.logic = KinematicsLogic(kinematics, np.radians(cfg.yaw_reference_deg), self.faults)
        if cfg.publish_robot_description:  # the URDF it runs with, latched for RViz & co.
            self._description_pub = self.create_publisher(String, "robot_description",
                                                          DESCRIPTION_QOS)
            self._description_pub.publish(String(data=self._urdf))
        self.stream = CommandStream(limits, cfg.velocity_scale, cfg.command_rate_hz)
        self.arrival = ArrivalWatch(np.radians(cfg.arrival_tolerance_deg))
        self._states: JointState | None = None
        self._states_pub = self.create_publisher(JointState, "arm_parameter_states", STATE_QOS)
        self._pose_pub = self.create_publisher(PoseStamped, "hand_pose", STATE_QOS)
        self._command_pub = self.create_publisher(Float64MultiArray, COMMAND_TOPIC, STATE_QOS)
        self._trajectory_pub = self.create_publisher(JointTrajectory, TRAJECTORY_TOPIC,
                                                     STATE_QOS)
        self._command_timer = self.create_timer(1.0 / cfg.command_rate_hz,
                                                self._on_command_timer)
        self._refused_pub = self.create_publisher(Float64MultiArray, REFUSED_TOPIC, STATE_QOS)
        self._reached_pub = self.create_publisher(Float64MultiArray, REACHED_TOPIC, STATE_QOS)
        self._commanded = 0
        self._refusals = 0
        self.create_subscription(JointState, "joint_states", self._on_joint_states, STATE_QOS)
        self.create_subscription(Float64MultiArray, "arm_parameter_command", self._on_command,
                                 STATE_QOS)
        self.get_logger().info(
            f"arm {', '.join(cfg.arm.joints)}; hand {cfg.arm.tcp_frame} in {cfg.arm.base_frame}; "
            f"commands ({cfg.command_interface}) within {cfg.velocity_scale:g} x the URDF "
            f"velocity limits ({', '.join(f'{v:g}' for v in limits.tolist())} rad/s), "
            f"streamed at {cfg.command_rate_hz:g} Hz")

    @property
    def kinematics(self) -> ArmKinematics:
        return self.logic.kinematics

    # -- parameters --------------------------------------------------------------------------
    def _check(self, cfg: KinematicsNodeConfig) -> None:
        """A changed arm config must still build a model (frames exist, held joints fit)."""
        if cfg.arm != self.kinematics.config:
            try:
                self._checked = (cfg.arm, ArmKinematics(self._urdf, cfg.arm))
            except (ConfigError, ValueError):
                raise
            except Exception as exc:  # Pinocchio may raise anything: a refusal, not a crash
                raise ValueError(f"the arm model cannot be built: {type(exc).__name__}: "
                                 f"{exc}") from exc

    def _on_change(self, cfg: KinematicsNodeConfig, changed: frozenset[str]) -> None:
        self.stream.velocity_scale = cfg.velocity_scale
        self.arrival.tolerance_rad = float(np.radians(cfg.arrival_tolerance_deg))
        if "command_interface" in changed:
            self.stream.goal = None  # the other interface takes over from the next command
        if "command_rate_hz" in changed:
            self.stream.rate_hz = cfg.command_rate_hz
            self.destroy_timer(self._command_timer)
            self._command_timer = self.create_timer(1.0 / cfg.command_rate_hz,
                                                    self._on_command_timer)
        self.logic.reference = np.radians(cfg.yaw_reference_deg)
        if cfg.arm != self.kinematics.config:
            if self._checked is not None and self._checked[0] == cfg.arm:
                self.logic.kinematics = self._checked[1]
            else:
                self.logic.kinematics = ArmKinematics(self._urdf, cfg.arm)
        self._checked = None

    # -- joints -> parameters ----------------------------------------------------------------
    def _on_joint_states(self, msg: JointState) -> None:
        out = self.logic.on_joint_states(msg.name, msg.position, header_stamp(msg.header))
        if out is None:
            return
        states = JointState()
        states.header.stamp = msg.header.stamp
        states.name = list(PARAMETER_NAMES)
        states.position = out.parameters.tolist()
        self._states = states
        self._states_pub.publish(states)
        pose = PoseStamped()
        pose.header.stamp = msg.header.stamp
        pose.header.frame_id = self.kinematics.config.base_frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
            out.tcp_position.tolist())
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = out.quaternion
        self._pose_pub.publish(pose)
        streaming = (self.params.config.command_interface == "forward_position"
                     and self.stream.active)
        arrived = self.arrival.arrived(self.logic.joints, streaming)
        if arrived is not None:  # labelled with the stamp of the state that shows it
            reached = Float64MultiArray(data=arrived.tolist())
            reached.layout.dim = [MultiArrayDimension(label=stamp_label(out.stamp), size=4,
                                                      stride=4)]
            self._reached_pub.publish(reached)

    def status_values(self) -> dict[str, str]:
        return {"joint commands": str(self._commanded), "IK refusals": str(self._refusals)}

    # -- parameters -> joints ----------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        out = self.logic.on_command(msg.data)
        if out is None:
            return
        if out.joints is not None:
            self._commanded += 1
            self.arrival.watch(np.asarray(msg.data, dtype=float), out.joints)
            if self.params.config.command_interface == "joint_trajectory":
                self._publish_trajectory(out.joints)
            else:
                self.stream.set_goal(out.joints, self.logic.joints, self._now())
                self._on_command_timer()  # the first step at once
            return
        assert out.refused is not None
        self._refusals += 1
        self._refused_pub.publish(Float64MultiArray(data=out.refused.tolist()))
        if self._states is not None:
            self._states_pub.publish(self._states)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds / NANOSECONDS

    def _on_command_timer(self) -> None:
        command = self.stream.tick(self._now())
        if command is not None:
            self._command_pub.publish(Float64MultiArray(data=command.tolist()))

    def _publish_trajectory(self, goal: np.ndarray) -> None:
        """One point at ``goal``, reached from the measured posture no faster than the limits
        (stamp 0: the controller starts it on arrival)."""
        start = self.logic.joints if self.logic.joints is not None else goal
        seconds = trajectory_time(start, goal, self.stream.speeds)
        msg = JointTrajectory()
        msg.joint_names = list(self.kinematics.joint_names)
        point = JointTrajectoryPoint()
        point.positions = goal.tolist()
        point.velocities = [0.0] * len(goal)
        ns = max(1, int(np.ceil(seconds * NANOSECONDS)))
        point.time_from_start = Duration(sec=ns // NANOSECONDS, nanosec=ns % NANOSECONDS)
        msg.points = [point]
        self._trajectory_pub.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run(KinematicsNode, args)


if __name__ == "__main__":
    sys.exit(main())

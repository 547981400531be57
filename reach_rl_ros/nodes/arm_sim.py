"""arm_sim: a simulated arm behind ros2_control's forward position controller interface.

Stands in for forward_command_controller + joint_state_broadcaster so that a real arm can
replace it unchanged: subscribes ``forward_position_controller/commands`` (positions in the
``joints`` order), publishes ``joint_states`` (every movable URDF joint) at ``rate_hz`` and,
with ``publish_on_command``, right after each command. Commands beyond a limit are clamped
with a warning; malformed or out-of-range ones are logged and dropped
(:mod:`reach_rl_ros.node_logic.arm_sim`), and every callback runs in a guard
(:class:`~reach_rl_ros.nodes.guarded.GuardedNode`); :attr:`ArmSimNode.faults` counts it all.
The motion model is :class:`reach_rl_ros.robot.joint_motion.JointMotion`: no joint moves
faster than its URDF velocity limit (or ``max_joint_speed`` when lower); only
``instant_motion_simulation_only`` reaches commands at once.

Time is the node's clock (sim time under ``use_sim_time``). With ``publish_clock`` the node
is the graph's clock: a wall-clock timer at ``clock_rate_hz`` advances sim time by
``real_time_factor`` × the wall time passed (a late tick counts at most
:data:`~reach_rl_ros.node_logic.arm_sim.MAX_CLOCK_TICK_NS` of it, so a loaded machine slows
sim time down rather than jumping it), publishes it on ``/clock``, moves the arm in it
and publishes joint_states every 1 / ``rate_hz`` sim seconds; give every node
``use_sim_time:=true`` and the whole graph runs ``real_time_factor`` times faster than wall
time, with the same velocity limits in sim time.

    python -m reach_rl_ros.nodes.arm_sim --ros-args --params-file config/arm_sim.yaml
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from reach_rl_ros.config.nodes import ArmSimConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.node_logic.arm_sim import COMMAND_TOPIC, ArmSimLogic, sim_clock_advance
from reach_rl_ros.nodes import STATE_QOS, run
from reach_rl_ros.nodes.guarded import GuardedNode
from reach_rl_ros.nodes.parameters import ConfigParameters, warn_unknown_parameters
from reach_rl_ros.robot.joint_motion import JointMotion, parse_urdf_joints, urdf_speed_limits
from reach_rl_ros.robot.urdf import urdf_text

NAME = "arm_sim"
NANOSECONDS = 1_000_000_000
__all__ = ["COMMAND_TOPIC", "NAME", "ArmSimNode", "main"]


class ArmSimNode(GuardedNode):
    """Integrates commanded joint positions and broadcasts the joint states."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)  # self.faults: dropped inputs, errors, last fault
        self.params = ConfigParameters(self, ArmSimConfig(),
                                       on_change=self.faults.guard("parameters",
                                                                   self._on_change))
        warn_unknown_parameters(self, self.params.specs)
        cfg = self.params.config
        try:
            joints = parse_urdf_joints(urdf_text(cfg.urdf_path, cfg.robot_description))
            initial = [math.radians(v) for v in cfg.initial_positions_deg]
            motion = JointMotion(joints, cfg.joints, initial)
        except (ConfigError, ValueError) as exc:
            self.params.fail(f"arm_sim cannot start: {exc}")
        self._urdf_speeds = urdf_speed_limits(joints)
        self._apply_speeds(motion, cfg)
        for clamp in motion.initial_clamps:
            self.get_logger().warning(f"initial_positions_deg: {clamp.describe()}")
        self._sim_ns: int | None = None
        """Sim time (ns) when this node publishes /clock, else None (the node clock)."""
        if cfg.publish_clock:
            self._sim_ns = time.time_ns()
            self._wall = time.monotonic_ns()
            self._next_state_ns = self._sim_ns
        self.logic = ArmSimLogic(motion, self.faults, self._now())
        self._publisher = self.create_publisher(JointState, "joint_states", STATE_QOS)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, STATE_QOS)
        self._timer: Timer | None = None
        if cfg.publish_clock:
            self._clock_pub = self.create_publisher(ClockMsg, "/clock", QoSProfile(depth=1))
            self._clock_timer = self.create_timer(
                1.0 / cfg.clock_rate_hz, self._on_clock,
                clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._timer = self.create_timer(1.0 / cfg.rate_hz, self._on_timer)
        speeds = ("instant (instant_motion_simulation_only)" if motion.instant else
                  "URDF velocity limits" + (f", at most {cfg.max_joint_speed:g} rad/s"
                                            if cfg.max_joint_speed else ""))
        clock = (f"; publishing /clock at {cfg.clock_rate_hz:g} Hz, {cfg.real_time_factor:g}x "
                 "real time" if cfg.publish_clock else "")
        self.get_logger().info(
            f"simulating {len(motion.names)} joints, commanding {len(cfg.joints)} "
            f"({', '.join(cfg.joints)}); joint_states at {cfg.rate_hz:g} Hz, joint speeds: "
            f"{speeds}{clock}")

    @property
    def motion(self) -> JointMotion:
        return self.logic.motion

    def _apply_speeds(self, motion: JointMotion, cfg: ArmSimConfig) -> None:
        if cfg.instant_motion_simulation_only:
            motion.max_speed = 0.0
            motion.speed_limits[:] = math.inf
        else:
            motion.max_speed = cfg.max_joint_speed
            motion.speed_limits[:] = self._urdf_speeds

    def _now(self) -> float:
        """Seconds on the clock the motion runs in: the published sim time, or the node's."""
        if self._sim_ns is not None:
            return self._sim_ns / NANOSECONDS
        return self.get_clock().now().nanoseconds / NANOSECONDS

    def _on_change(self, cfg: ArmSimConfig, changed: frozenset[str]) -> None:
        if changed & {"max_joint_speed", "instant_motion_simulation_only"}:
            self.logic.step(self._now())  # the old speed applies up to now
            self._apply_speeds(self.motion, cfg)
            if self.motion.instant:
                self.motion.advance(0.0)
        if "rate_hz" in changed and self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / cfg.rate_hz, self._on_timer)
        if "clock_rate_hz" in changed and self._sim_ns is not None:
            self.destroy_timer(self._clock_timer)
            self._clock_timer = self.create_timer(
                1.0 / cfg.clock_rate_hz, self._on_clock,
                clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_clock(self) -> None:
        """Advance sim time by real_time_factor × the wall time since the last tick (at
        most MAX_CLOCK_TICK_NS of it: a late tick slows sim time, never jumps it)."""
        assert self._sim_ns is not None
        wall = time.monotonic_ns()
        self._sim_ns += sim_clock_advance(wall - self._wall, self.params.config.real_time_factor)
        self._wall = wall
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(self._sim_ns, NANOSECONDS)
        self._clock_pub.publish(msg)
        self.logic.step(self._now())
        if self._sim_ns >= self._next_state_ns:
            period = int(NANOSECONDS / self.params.config.rate_hz)
            self._next_state_ns = max(self._next_state_ns + period, self._sim_ns)
            self._publish()

    def _on_timer(self) -> None:
        self.logic.step(self._now())
        self._publish()

    def _on_command(self, msg: Float64MultiArray) -> None:
        if self.logic.on_command(msg.data, self._now()) and \
                self.params.config.publish_on_command:
            self._publish()

    def _publish(self) -> None:
        state = self.logic.state()
        if state is None:
            return
        names, positions, velocities = state
        msg = JointState()
        # stamped with the time the posture is at, so positions and stamps agree to the
        # nanosecond however late the publishing comes (the speed a subscriber sees is true)
        ns = round(self.logic.time * NANOSECONDS) if self._sim_ns is None else self._sim_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, NANOSECONDS)
        msg.name = list(names)
        msg.position = positions
        msg.velocity = velocities
        self._publisher.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run(ArmSimNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""arm_sim: a simulated arm behind ros2_control's forward position controller interface.

Stands in for forward_command_controller + joint_state_broadcaster so that a real arm can
replace it unchanged: subscribes ``forward_position_controller/commands`` (positions in the
``joints`` order), publishes ``joint_states`` (every movable URDF joint) at ``rate_hz`` and,
with ``publish_on_command``, right after each command. Commands beyond a limit are clamped
with a warning; malformed or out-of-range ones are logged and dropped
(:mod:`reach_rl_ros.node_logic.arm_sim`), and every callback runs in a guard
(:class:`~reach_rl_ros.nodes.guarded.GuardedNode`); :attr:`ArmSimNode.faults` counts it all.
The motion model is :class:`reach_rl_ros.robot.joint_motion.JointMotion`.

    python -m reach_rl_ros.nodes.arm_sim --ros-args --params-file config/arm_sim.yaml
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Any

from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from reach_rl_ros.config.nodes import ArmSimConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.node_logic.arm_sim import COMMAND_TOPIC, ArmSimLogic
from reach_rl_ros.nodes import STATE_QOS, run
from reach_rl_ros.nodes.guarded import GuardedNode
from reach_rl_ros.nodes.parameters import ConfigParameters, warn_unknown_parameters
from reach_rl_ros.robot.joint_motion import JointMotion, parse_urdf_joints
from reach_rl_ros.robot.urdf import urdf_text

NAME = "arm_sim"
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
            motion = JointMotion(joints, cfg.joints, initial, cfg.max_joint_speed)
        except (ConfigError, ValueError) as exc:
            self.params.fail(f"arm_sim cannot start: {exc}")
        for clamp in motion.initial_clamps:
            self.get_logger().warning(f"initial_positions_deg: {clamp.describe()}")
        self.logic = ArmSimLogic(motion, self.faults, time.monotonic())
        self._publisher = self.create_publisher(JointState, "joint_states", STATE_QOS)
        self.create_subscription(Float64MultiArray, COMMAND_TOPIC, self._on_command, STATE_QOS)
        self._timer: Timer = self.create_timer(1.0 / cfg.rate_hz, self._on_timer)
        self.get_logger().info(
            f"simulating {len(motion.names)} joints, commanding {len(cfg.joints)} "
            f"({', '.join(cfg.joints)}); joint_states at {cfg.rate_hz:g} Hz, max joint speed "
            f"{cfg.max_joint_speed:g} (0: instant)")

    @property
    def motion(self) -> JointMotion:
        return self.logic.motion

    def _on_change(self, cfg: ArmSimConfig, changed: frozenset[str]) -> None:
        if "max_joint_speed" in changed:
            self.logic.step(time.monotonic())  # the old speed applies up to now
            self.motion.max_speed = cfg.max_joint_speed
        if "rate_hz" in changed:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / cfg.rate_hz, self._on_timer)

    def _on_timer(self) -> None:
        self.logic.step(time.monotonic())
        self._publish()

    def _on_command(self, msg: Float64MultiArray) -> None:
        if self.logic.on_command(msg.data, time.monotonic()) and \
                self.params.config.publish_on_command:
            self._publish()

    def _publish(self) -> None:
        state = self.logic.state()
        if state is None:
            return
        names, positions, velocities = state
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(names)
        msg.position = positions
        msg.velocity = velocities
        self._publisher.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run(ArmSimNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""coach: the teacher's step for every new arm state (its logic: :mod:`node_logic.coach`).

Subscribes ``arm_parameter_states`` (the four parameters, looked up by name) and ``target_pose``
(base frame); publishes ``coach_command`` (std_msgs/Float64MultiArray: the teacher's step in the
four parameters, radians, in the order of :data:`reach_rl_ros.robot.sf_params.PARAMETER_NAMES`; its
one layout dimension is labelled ``stamp <sec>.<nanosec>`` with the stamp of the state it
answers) for each new state, and again for a state that stays (``republish_s``). The teacher is
chosen by ``source``: ``natural_posture`` (toward the Soechting–Flanders posture for the target)
or ``policy`` (a weights file saved by an earlier learning run; it must hold weights for the
target). A learner in ``coached`` mode executes the steps and learns from them.

Every value taken from a message is bounded (:mod:`reach_rl_ros.node_logic.inputs`); a
message outside is dropped with a warning naming the topic, the field and the bound, throttled
per cause. Every callback, timer and service runs guarded
(:class:`~reach_rl_ros.nodes.guarded.GuardedNode`); the faults are counted in ``node.faults``.

    python -m reach_rl_ros.nodes.coach_node --ros-args --params-file config/coach.yaml
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from reach_rl_ros.config.nodes import CoachNodeConfig
from reach_rl_ros.node_logic.coach import CoachLoop, CoachTopics
from reach_rl_ros.node_logic.inputs import InputError, stamp_label
from reach_rl_ros.nodes import STATE_QOS, header_stamp, run
from reach_rl_ros.nodes.guarded import GuardedNode
from reach_rl_ros.nodes.parameters import ConfigParameters, warn_unknown_parameters

NAME = "coach"


class CoachNode(GuardedNode):
    """A teacher over topics; translations only."""

    def status_values(self) -> dict[str, str]:
        return {"coach commands": str(self.loop.commands)}

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)
        self.params = ConfigParameters(self, CoachNodeConfig(), check=self._check,
                                       on_change=self._on_change)
        warn_unknown_parameters(self, self.params.specs)
        cfg = self.params.config
        self._pub = self.create_publisher(Float64MultiArray, "coach_command", STATE_QOS)
        try:
            self.loop = CoachLoop(cfg, self._publish, self._log, warn=self.faults.warn,
                                  node_name=self.get_fully_qualified_name())
        except ValueError as exc:
            self.params.fail(f"coach cannot start with source {cfg.source}: {exc}")
        self.topics = CoachTopics(self.loop)
        self.create_subscription(JointState, "arm_parameter_states", self._on_states, STATE_QOS)
        self.create_subscription(PoseStamped, "target_pose", self._on_target, 10)
        what = (f"policy {self.loop.policy_path(cfg)}" if cfg.source == "policy"
                else "the Soechting–Flanders natural posture")
        self.get_logger().info(f"coaching toward {what}; waiting for target_pose in "
                               f"{cfg.base_frame}")

    def _log(self, level: str, text: str) -> None:
        logger = self.get_logger()  # one call site per severity: rclpy insists on that
        if level == "warn":
            self.faults.warn("coach", text)
        else:
            logger.info(text)

    def _publish(self, step: np.ndarray, stamp: tuple[int, int] | None) -> None:
        msg = Float64MultiArray(data=[float(v) for v in step])
        if stamp is not None:  # which state this answers (the data stays the 4 values)
            msg.layout.dim = [MultiArrayDimension(label=stamp_label(stamp), size=4, stride=4)]
        self._pub.publish(msg)

    # -- parameters --------------------------------------------------------------------------
    def _check(self, cfg: CoachNodeConfig) -> None:
        """A new teacher must be makeable (e.g. the policy file exists and fits) before the
        change is accepted; ValueError refuses it with the reason."""
        CoachLoop(cfg, node_name=self.get_fully_qualified_name())

    def _on_change(self, cfg: CoachNodeConfig, changed: frozenset[str]) -> None:
        self.loop.set_config(cfg)

    # -- messages ----------------------------------------------------------------------------
    def _take(self, deliver: Any, *args: Any) -> None:
        """Hand a message's fields to the topics logic; a dropped one becomes a warning."""
        try:
            deliver(*args)
        except InputError as exc:
            self.faults.warn(exc.cause, str(exc))

    def _on_states(self, msg: JointState) -> None:
        self._take(self.topics.arm_parameter_states, msg.name, msg.position,
                   header_stamp(msg.header), self.get_clock().now().nanoseconds * 1e-9)

    def _on_target(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        self._take(self.topics.target_pose, msg.header.frame_id, (p.x, p.y, p.z))


def main(args: Sequence[str] | None = None) -> int:
    return run(CoachNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""learner: the paper's learner over topics (its logic: :mod:`node_logic.learner_loop`).

Subscribes ``arm_parameter_states`` (the four parameters, looked up by name) with
``hand_pose`` (paired by stamp), ``target_pose``, ``coach_command`` (the coach's step, used in
``coached`` mode) and ``arm_parameter_command_refused`` (the kinematics node's echo of a
command beyond the joint limits: retry at once); publishes
``arm_parameter_command``,
``~/trial_result`` (one JSON object per trial) and ``~/vector_field`` (arrows along the hand's
steps of the last trial). Services ``~/reset``, ``~/save``, ``~/load`` (std_srvs/Trigger; the
file is the ``weights_file`` parameter, a plain name in the ``weights_dir`` folder; a load
that does not check out whole changes nothing, a running trial included). Every parameter of
:class:`~reach_rl_ros.config.nodes.LearnerNodeConfig` is a ROS parameter; learning rate, noise,
rewards, mode and the rest change at run time, the kernel layout does not.

Every value taken from a message is bounded (:mod:`reach_rl_ros.node_logic.inputs`;
``workspace_radius_m`` for positions); a message outside is dropped with a warning naming the
topic, the field and the bound, throttled per cause. Every callback, timer and service runs
guarded (:class:`~reach_rl_ros.nodes.guarded.GuardedNode`); the faults are counted in
``node.faults``.

    python -m reach_rl_ros.nodes.learner_node --ros-args --params-file config/learner.yaml
"""

from __future__ import annotations

import itertools
import json
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.node_logic.coach import coach_stamp
from reach_rl_ros.node_logic.inputs import InputError
from reach_rl_ros.node_logic.learner_loop import LearnerLoop, LearnerTopics
from reach_rl_ros.nodes import STATE_QOS, header_stamp, run
from reach_rl_ros.nodes.guarded import GuardedNode
from reach_rl_ros.nodes.parameters import ConfigParameters, warn_unknown_parameters

NAME = "learner"
WARN_EVERY_S = 2.0
TICK_S = 0.01


class LearnerNode(GuardedNode):
    """Trials, learning and persistence of one learner; translations only."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)
        self._trials = self._reached = 0  # for /diagnostics
        self.params = ConfigParameters(self, LearnerNodeConfig(), on_change=self._on_change)
        warn_unknown_parameters(self, self.params.specs)
        cfg = self.params.config
        self._command_pub = self.create_publisher(Float64MultiArray, "arm_parameter_command",
                                                  STATE_QOS)
        self._trial_pub = self.create_publisher(String, "~/trial_result", 10)
        self._field_pub = self.create_publisher(MarkerArray, "~/vector_field", 1)
        try:
            self.loop = LearnerLoop(cfg, self._publish_command, self._publish_trial, self._log,
                                    mode_changed=self._mode_changed, warn=self.faults.warn,
                                    node_name=self.get_fully_qualified_name())
            path = self.loop.weights_path()
        except ValueError as exc:
            self.params.fail(f"cannot use weights_file {cfg.weights_file!r} in weights_dir "
                             f"{cfg.weights_dir!r}: {exc}")
        self.topics = LearnerTopics(self.loop)
        self.get_logger().info(f"weights: {path}")
        if cfg.load_on_start and path.is_file():
            try:
                self.loop.agent.load(path)
            except (OSError, ValueError) as exc:
                self.params.fail(f"cannot resume from {path}: {exc} (move the file away, or "
                                 "set load_on_start:=false to start afresh and overwrite it)")
            self.get_logger().info(f"resumed from {path}: target {self.loop.agent.target}, "
                                   f"{self.loop.agent.trial} trials")
        self.create_subscription(JointState, "arm_parameter_states", self._on_states, STATE_QOS)
        self.create_subscription(PoseStamped, "hand_pose", self._on_hand, STATE_QOS)
        self.create_subscription(PoseStamped, "target_pose", self._on_target, 10)
        self.create_subscription(Float64MultiArray, "arm_parameter_command_refused",
                                 self._on_refused, STATE_QOS)
        self._coach_sub = self.create_subscription(Float64MultiArray, "coach_command",
                                                   self._on_coach, STATE_QOS)
        self._coaches = 0
        self.loop.coach_connected = False
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(Trigger, "~/save", self._on_save)
        self.create_service(Trigger, "~/load", self._on_load)
        self.create_timer(TICK_S, self._on_tick)
        self.get_logger().info(f"mode {cfg.mode}; waiting for target_pose in {cfg.base_frame}")

    # -- helpers -----------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _log(self, level: str, text: str) -> None:
        logger = self.get_logger()  # one call site per severity: rclpy insists on that
        if level == "error":
            logger.error(text)
        elif level == "warn":
            self.faults.warn("learner", text)
        else:
            logger.info(text)

    def _publish_command(self, radians: np.ndarray) -> None:
        self._command_pub.publish(Float64MultiArray(data=[float(v) for v in radians]))

    def status_values(self) -> dict[str, str]:
        loop = self.loop
        return {"mode": loop.config.mode, "trials": str(self._trials),
                "reached": str(self._reached), "targets": str(len(loop.agent.targets)),
                "coach missing": str(loop.coach_missing)}

    def _publish_trial(self, result: TrialResult) -> None:
        self._trials += 1
        self._reached += int(result.reached)
        data = json.loads(result.to_json())
        data["target"] = self.loop.agent.target
        self._trial_pub.publish(String(data=json.dumps(data)))
        cfg = self.loop.config
        if cfg.autosave:
            self._save(quiet=True)
        if cfg.vector_field_every and self.loop.trials_for_target % cfg.vector_field_every == 0:
            self._publish_field()

    def _save(self, quiet: bool = False) -> tuple[bool, str]:
        name = self.loop.config.weights_file
        try:
            path = self.loop.save_weights()
        except (OSError, ValueError) as exc:
            self.get_logger().error(f"could not save the weights to {name} in "
                                    f"{self.loop.weights_dir}: {exc}",
                                    throttle_duration_sec=WARN_EVERY_S)
            return False, f"could not save to {name} in {self.loop.weights_dir}: {exc}"
        if not quiet:
            self.get_logger().info(f"saved the weights to {path}")
        return True, f"saved {len(self.loop.agent.targets)} target(s) to {path}"

    def _publish_field(self) -> None:
        """Arrows along the hand's steps of the last trial: the learned policy in action."""
        frame = self.loop.config.base_frame
        markers = MarkerArray()
        clear = Marker()
        clear.header.frame_id = frame
        clear.action = Marker.DELETEALL
        markers.markers.append(clear)
        path = self.loop.last_path
        for i, (a, b) in enumerate(itertools.pairwise(path)):
            m = Marker()
            m.header.frame_id = frame
            m.header.stamp = self.get_clock().now().to_msg()
            m.ns = "learner_steps"
            m.id = i
            m.type = Marker.ARROW
            m.action = Marker.ADD
            m.points = [Point(x=float(a[0]), y=float(a[1]), z=float(a[2])),
                        Point(x=float(b[0]), y=float(b[1]), z=float(b[2]))]
            m.scale.x, m.scale.y, m.scale.z = 0.004, 0.008, 0.01
            m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.4, 0.9, 0.9
            m.pose.orientation.w = 1.0
            markers.markers.append(m)
        self._field_pub.publish(markers)

    def destroy_node(self) -> None:
        """Save once more on the way out (autosave), so a stop loses nothing learned."""
        if self.loop.config.autosave:
            self._save(quiet=True)
        self.loop.agent.close()  # the evicted targets' files (all in the file just saved)
        super().destroy_node()

    # -- parameters --------------------------------------------------------------------------
    def _on_change(self, cfg: LearnerNodeConfig, changed: frozenset[str]) -> None:
        self.loop.set_config(cfg, self._now())
        self.get_logger().info(f"parameters changed: {', '.join(sorted(changed))}")

    def _mode_changed(self, mode: str) -> None:
        """The loop left coached mode by itself: the mode parameter follows."""
        result = self.set_parameters([Parameter("mode", value=mode)])[0]
        if not result.successful:
            self.get_logger().error(f"could not set mode to {mode}: {result.reason}")

    # -- messages ----------------------------------------------------------------------------
    def _take(self, deliver: Any, *args: Any) -> None:
        """Hand a message's fields to the topics logic; a dropped one becomes a warning."""
        try:
            deliver(*args)
        except InputError as exc:
            self.faults.warn(exc.cause, str(exc))

    def _on_states(self, msg: JointState) -> None:
        self._take(self.topics.arm_parameter_states, msg.name, msg.position,
                   header_stamp(msg.header), self._now())

    def _on_hand(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        self._take(self.topics.hand_pose, msg.header.frame_id, (p.x, p.y, p.z),
                   header_stamp(msg.header), self._now())

    def _on_target(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        self._take(self.topics.target_pose, msg.header.frame_id, (p.x, p.y, p.z), self._now())

    def _on_coach(self, msg: Float64MultiArray) -> None:
        self._take(self.topics.coach_command, msg.data, coach_stamp(msg), self._now())

    def _on_refused(self, msg: Float64MultiArray) -> None:
        self._take(self.topics.refused, msg.data, self._now())

    def _on_tick(self) -> None:
        coaches = self._coach_sub.get_publisher_count()
        if coaches != self._coaches:  # a coach appeared or went: say so (it matters when coached)
            self._coaches = coaches
            self.loop.coach_connected = coaches > 0
            self.get_logger().info(f"coach_command has {coaches} publisher(s)")
        self.loop.on_tick(self._now())

    # -- services ----------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.loop.reset(self._now())
        response.success, response.message = True, "forgot all learning (every target)"
        self.get_logger().info(response.message)
        return response

    def _on_save(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        response.success, response.message = self._save()
        return response

    def _on_load(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        try:
            path = self.loop.load_weights(self._now())
        except (OSError, ValueError) as exc:
            response.success, response.message = False, f"nothing loaded, nothing lost: {exc}"
            self.get_logger().warning(response.message)
            return response
        response.success = True
        response.message = (f"loaded {path}: target {self.loop.agent.target}, "
                            f"{self.loop.agent.trial} trials")
        self.get_logger().info(response.message)
        return response


def main(args: Sequence[str] | None = None) -> int:
    return run(LearnerNode, args)


if __name__ == "__main__":
    sys.exit(main())

"""learner: the paper's learner over topics (its logic: :mod:`node_logic.learner_loop`).

Subscribes ``arm_parameter_states`` (the four parameters, looked up by name) with
``hand_pose`` (paired by stamp), ``target_pose``, ``coach_command`` (the coach's step, used in
``coached`` mode), ``arm_parameter_command_refused`` (the kinematics node's echo of a
command beyond the joint limits: retry at once) and ``arm_parameter_command_reached`` (its
echo of a command whose goal the arm has reached: the next state ends the step); publishes
``arm_parameter_command``,
``~/trial_result`` (one JSON object per trial) and, for rqt_plot and PlotJuggler, one plain
number per trial on each of ``~/trial_steps`` (std_msgs/Int32), ``~/trial_reached``
(std_msgs/Bool), ``~/trial_return`` (std_msgs/Float64) and ``~/trial_path_limit``
(std_msgs/Int32). ``~/target_marker`` (visualization_msgs/Marker, a sphere of
``target_radius``) and ``~/vector_field`` (MarkerArray) are transient local, depth 1: an RViz
started late still gets them. The vector field holds the arrows along the hand's steps of the
last trial (namespace ``learner_steps``, one ARROW each) and the learned policy (namespace
``policy``, one LINE_LIST): at up to 48 postures the learner visited, the step its current
weights choose there (eqs. 1-3, no noise), drawn from the hand measured at that posture along
the hand displacement a linear fit of the nearest observed steps predicts for it
(:meth:`~reach_rl_ros.node_logic.learner_loop.LearnerLoop.policy_field`; the learner has no
kinematics, only what it saw). Services ``~/reset``, ``~/save``, ``~/load`` (std_srvs/Trigger; the
file is the ``weights_file`` parameter, a plain name in the ``weights_dir`` folder; a load
that does not check out whole changes nothing, a running trial included). Every parameter of
:class:`~reach_rl_ros.config.nodes.LearnerNodeConfig` is a ROS parameter; learning rate, noise,
rewards, mode and the rest change at run time, the kernel layout does not.

``target_mode`` (read-only) chooses what a new ``target_pose`` starts from: ``per_target``
(the paper's learner: weights of its own, from zero) or ``field`` (one field over posture and
target for every target: a target never seen starts from what the others taught; the coach
leads only where the field does not know the way yet; ``weights_file`` holds the field).

It is a managed (lifecycle) node: *configure* samples the kernel layout and loads the weights
(``load_on_start``) and subscribes; *activate* starts commanding the arm; *deactivate* stops
commanding, so the arm holds its last setpoint, and abandons a running trial as a mode change
does (its learning undone); *cleanup* saves (``autosave``) and drops all of it; *shutdown*
likewise. With ``autostart`` (default true; read-only) it configures and activates itself at
startup, as ``ros2 run`` users expect; with false it waits unconfigured for a lifecycle manager
or ``ros2 lifecycle set /learner configure``. ``mode`` (learn, exploit, coached, idle) is what
the learner does while active.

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
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, Int32, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.node_logic.inputs import InputError, labelled_stamp
from reach_rl_ros.node_logic.learner_loop import LearnerLoop, LearnerTopics
from reach_rl_ros.nodes import STATE_QOS, header_stamp, run
from reach_rl_ros.nodes.guarded import GuardedLifecycleNode
from reach_rl_ros.nodes.parameters import (
    ConfigParameters,
    ParameterStartupError,
    warn_unknown_parameters,
)

NAME = "learner"
WARN_EVERY_S = 2.0
TICK_S = 0.01
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The target marker and the vector field: the latest one, kept for late subscribers."""


class LearnerNode(GuardedLifecycleNode):
    """Trials, learning and persistence of one learner; translations only."""

    def __init__(self, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context`` for several graphs)."""
        super().__init__(NAME, **node_options)
        self._trials = self._reached = 0  # for /diagnostics
        self.loop: LearnerLoop | None = None
        """The learner's logic while configured (None when unconfigured)."""
        self.topics: LearnerTopics | None = None
        self._startup_error: ParameterStartupError | None = None
        self._entities: list[tuple[Any, Any]] = []  # (destroy, entity) made at configure
        self._target_shown: np.ndarray | None = None
        autostart = self.declare_parameter(
            "autostart", True, ParameterDescriptor(
                description="Configure and activate at startup; false: wait unconfigured for a "
                            "lifecycle manager (or ros2 lifecycle set)", read_only=True)).value
        self.params = ConfigParameters(self, LearnerNodeConfig(), on_change=self._on_change)
        warn_unknown_parameters(self, self.params.specs)
        self._command_pub = self.create_publisher(Float64MultiArray, "arm_parameter_command",
                                                  STATE_QOS)
        self._trial_pub = self.create_publisher(String, "~/trial_result", 10)
        self._metric_pubs = (self.create_publisher(Int32, "~/trial_steps", 10),
                             self.create_publisher(Bool, "~/trial_reached", 10),
                             self.create_publisher(Float64, "~/trial_return", 10),
                             self.create_publisher(Int32, "~/trial_path_limit", 10))
        self._field_pub = self.create_publisher(MarkerArray, "~/vector_field", LATCHED_QOS)
        self._target_pub = self.create_publisher(Marker, "~/target_marker", LATCHED_QOS)
        if not autostart:
            self.get_logger().info("unconfigured (autostart false): waiting for configure")
            return
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise self._startup_error or ParameterStartupError("configure failed")
        self.trigger_activate()

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self.guard_transition("configure", self._configure)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        def activate() -> None:
            assert self.loop is not None
            self.loop.release(self._now())
            self.get_logger().info(f"active: mode {self.loop.config.mode}")

        return self.guard_transition("activate", activate)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        def deactivate() -> None:
            assert self.loop is not None
            self.loop.hold(self._now())
            self.get_logger().info("inactive: no more arm commands, the arm holds its setpoint")

        return self.guard_transition("deactivate", deactivate)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self.guard_transition("cleanup", self._unconfigure)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self.guard_transition("shutdown", self._unconfigure)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        return self.guard_transition("error", self._unconfigure)

    def _configure(self) -> TransitionCallbackReturn | None:
        """Sample the kernel layout, load the weights (load_on_start), subscribe."""
        try:
            self._build_loop()
        except ParameterStartupError as exc:  # logged by params.fail
            self._startup_error = exc
            self.loop = self.topics = None
            return TransitionCallbackReturn.FAILURE
        keep = self._entities.append
        keep((self.destroy_subscription, self.create_subscription(
            JointState, "arm_parameter_states", self._on_states, STATE_QOS)))
        keep((self.destroy_subscription, self.create_subscription(
            PoseStamped, "hand_pose", self._on_hand, STATE_QOS)))
        keep((self.destroy_subscription, self.create_subscription(
            PoseStamped, "target_pose", self._on_target, 10)))
        keep((self.destroy_subscription, self.create_subscription(
            Float64MultiArray, "arm_parameter_command_refused", self._on_refused, STATE_QOS)))
        keep((self.destroy_subscription, self.create_subscription(
            Float64MultiArray, "arm_parameter_command_reached", self._on_reached, STATE_QOS)))
        self._coach_sub = self.create_subscription(Float64MultiArray, "coach_command",
                                                   self._on_coach, STATE_QOS)
        keep((self.destroy_subscription, self._coach_sub))
        self._coaches = 0
        for name, callback in (("~/reset", self._on_reset), ("~/save", self._on_save),
                               ("~/load", self._on_load)):
            keep((self.destroy_service, self.create_service(Trigger, name, callback)))
        keep((self.destroy_timer, self.create_timer(TICK_S, self._on_tick)))
        cfg = self.params.config
        self.get_logger().info(f"configured: mode {cfg.mode}; waiting for target_pose in "
                               f"{cfg.base_frame}")
        return None

    def _build_loop(self) -> None:
        cfg = self.params.config
        try:
            loop = LearnerLoop(cfg, self._publish_command, self._publish_trial, self._log,
                               mode_changed=self._mode_changed, warn=self.faults.warn,
                               node_name=self.get_fully_qualified_name())
            path = loop.weights_path()
        except ValueError as exc:
            self.params.fail(f"cannot use weights_file {cfg.weights_file!r} in weights_dir "
                             f"{cfg.weights_dir!r}: {exc}")
        loop.enabled = False  # until activated
        self.get_logger().info(f"weights: {path}")
        if cfg.load_on_start and path.is_file():
            try:
                loop.load_file(path)
            except (OSError, ValueError) as exc:
                self.params.fail(f"cannot resume from {path}: {exc} (move the file away, or "
                                 "set load_on_start:=false to start afresh and overwrite it)")
            self.get_logger().info(f"resumed from {path}: {loop.describe_learning()}")
        loop.coach_connected = False
        self.loop = loop
        self.topics = LearnerTopics(loop)

    def _unconfigure(self) -> None:
        """Save (autosave) and drop the learner, its subscriptions, services and timer."""
        entities, self._entities = self._entities, []
        for destroy, entity in entities:
            destroy(entity)
        if self.loop is not None:
            self.loop.enabled = False
            if self.loop.config.autosave:
                self._save(quiet=True)
            self.loop.close()
        self.loop = self.topics = None
        self._target_shown = None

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
        state = self._state_machine.current_state[1]
        if loop is None:
            return {"lifecycle": state}
        return {"lifecycle": state, "mode": loop.config.mode, "trials": str(self._trials),
                "reached": str(self._reached), "targets": str(loop.targets_known),
                "coach missing": str(loop.coach_missing)}

    def _publish_trial(self, result: TrialResult) -> None:
        assert self.loop is not None
        self._trials += 1
        self._reached += int(result.reached)
        data = json.loads(result.to_json())
        data["target"] = self.loop.target_name
        self._trial_pub.publish(String(data=json.dumps(data)))
        steps, reached, returns, limit = self._metric_pubs
        steps.publish(Int32(data=int(result.steps)))
        reached.publish(Bool(data=bool(result.reached)))
        returns.publish(Float64(data=float(result.returns)))
        limit.publish(Int32(data=int(result.path_limit)))
        cfg = self.loop.config
        if cfg.autosave:
            self._save(quiet=True)
        if cfg.vector_field_every and self.loop.trials_for_target % cfg.vector_field_every == 0:
            self._publish_field()

    def _save(self, quiet: bool = False) -> tuple[bool, str]:
        assert self.loop is not None
        name = self.loop.config.weights_file
        try:
            path = self.loop.save_weights()
        except (OSError, ValueError) as exc:
            self.get_logger().error(f"could not save the weights to {name} in "
                                    f"{self.loop.weights_dir}: {exc}",
                                    throttle_duration_sec=WARN_EVERY_S)
            return False, f"could not save to {name} in {self.loop.weights_dir}: {exc}"
        if quiet:  # after every trial: no answer to build (it scans the whole field)
            return True, ""
        self.get_logger().info(f"saved the weights to {path}")
        return True, f"saved {self.loop.describe_learning()} to {path}"

    def _publish_field(self) -> None:
        """Arrows along the hand's steps of the last trial, and the learned policy at the
        postures visited (one LINE_LIST: the module's docstring)."""
        assert self.loop is not None
        frame = self.loop.config.base_frame
        stamp = self.get_clock().now().to_msg()
        markers = MarkerArray()
        clear = Marker()
        clear.header.frame_id = frame
        clear.action = Marker.DELETEALL
        markers.markers.append(clear)
        path = self.loop.last_path
        for i, (a, b) in enumerate(itertools.pairwise(path)):
            m = Marker()
            m.header.frame_id = frame
            m.header.stamp = stamp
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
        field = self.loop.policy_field()
        if field:
            m = Marker()
            m.header.frame_id, m.header.stamp = frame, stamp
            m.ns, m.id, m.type, m.action = "policy", 0, Marker.LINE_LIST, Marker.ADD
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                        for pair in field for p in pair]
            m.scale.x = 0.003
            m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.55, 0.0, 0.9
            m.pose.orientation.w = 1.0
            markers.markers.append(m)
        self._field_pub.publish(markers)

    def _publish_target(self) -> None:
        """The target as a sphere of target_radius (transient local: a late RViz sees it)."""
        assert self.loop is not None
        target = self.loop.target
        if target is None or (self._target_shown is not None
                              and np.array_equal(target, self._target_shown)):
            return
        self._target_shown = target.copy()
        m = Marker()
        m.header.frame_id = self.loop.config.base_frame
        m.header.stamp = self.get_clock().now().to_msg()
        m.ns, m.id, m.type, m.action = "target", 0, Marker.SPHERE, Marker.ADD
        m.pose.position = Point(x=float(target[0]), y=float(target[1]), z=float(target[2]))
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 2.0 * self.loop.config.target_radius
        m.color.r, m.color.g, m.color.b, m.color.a = 0.1, 0.8, 0.2, 0.6
        self._target_pub.publish(m)

    def destroy_node(self) -> None:
        """Save once more on the way out (autosave), so a stop loses nothing learned; the
        evicted targets' files go (all in the file just saved)."""
        self._unconfigure()
        super().destroy_node()

    # -- parameters --------------------------------------------------------------------------
    def _on_change(self, cfg: LearnerNodeConfig, changed: frozenset[str]) -> None:
        if self.loop is not None:  # unconfigured: configure takes the new values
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
        self._publish_target()

    def _on_coach(self, msg: Float64MultiArray) -> None:
        self._take(self.topics.coach_command, msg.data, labelled_stamp(msg), self._now())

    def _on_refused(self, msg: Float64MultiArray) -> None:
        self._take(self.topics.refused, msg.data, self._now())

    def _on_reached(self, msg: Float64MultiArray) -> None:
        self._take(self.topics.reached, msg.data, labelled_stamp(msg), self._now())

    def _on_tick(self) -> None:
        assert self.loop is not None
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
        response.message = f"loaded {path}: {self.loop.describe_learning()}"
        self.get_logger().info(response.message)
        return response


def main(args: Sequence[str] | None = None) -> int:
    return run(LearnerNode, args)


if __name__ == "__main__":
    sys.exit(main())

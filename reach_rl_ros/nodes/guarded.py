"""A node whose callbacks cannot kill it, and that says when its name is taken.

:class:`GuardedNode` is an rclpy Node that runs every subscription callback, timer and service
it creates — its own and those rclpy creates for it, such as the parameter services — inside
:meth:`FaultLog.guard <reach_rl_ros.node_logic.robust.FaultLog.guard>`: an unexpected
exception is logged with its traceback, that one input is dropped, the node keeps running (a
service answers with an empty or ``success = False`` response). Its warnings go through
:attr:`GuardedNode.faults` (throttled per cause, counted: ``faults.counts``, ``faults.errors``,
``faults.last_fault``, ``faults.dropped``; a /diagnostics publisher can read them).

For the first :data:`NAME_CHECKS` × :data:`NAME_CHECK_S` seconds after start a timer looks at
the graph and warns, once, when another node has the same fully qualified name: both would
share parameters and services, and tools cannot tell them apart. It looks more than once
because discovery on a busy machine can take longer than one period.

About once a second (:data:`DIAGNOSTICS_PERIOD_S`) the node publishes its status on
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, as rqt_robot_monitor and the diagnostic
aggregator expect): one status named after the node, level OK / WARN (an input dropped in the
last 10 s) / ERROR (an unexpected exception in the last 10 s), the last fault, the counters,
and whatever :meth:`GuardedNode.status_values` adds for the node (trials, IK refusals, ...).

The guard lives in one place, :class:`GuardMixin`, put in front of an rclpy node class:
:class:`GuardedNode` over ``rclpy.node.Node`` and :class:`GuardedLifecycleNode` over
``rclpy.lifecycle.LifecycleNode`` (a managed node: configure, activate, deactivate, cleanup,
shutdown through ``~/change_state``). rclpy creates a lifecycle node's own services directly,
not through ``create_service``, and turns an exception in a transition callback into a silent
ERROR; :meth:`GuardedLifecycleNode.guard_transition` runs a transition's work guarded, so an
unexpected exception is logged and counted like any other and the transition fails.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node

from reach_rl_ros.node_logic.robust import FaultLog

NAME_CHECK_S = 2.0
"""How often (s) the graph is checked for another node of the same name after start."""
NAME_CHECKS = 5
"""How many times it is checked (the check stops at the first warning)."""
DIAGNOSTICS_PERIOD_S = 1.0
"""How often the node's status goes to /diagnostics."""
LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN,
          "ERROR": DiagnosticStatus.ERROR}


class _NodeLogger:
    """The node's logger, looked up when a line is logged (the FaultLog exists before the
    Node is initialised, so that the services rclpy creates in ``Node.__init__`` are guarded
    too)."""

    def __init__(self, node: Node) -> None:
        self._node = node

    def warning(self, text: str) -> None:
        self._node.get_logger().warning(text)

    def error(self, text: str) -> None:
        self._node.get_logger().error(text)


class GuardMixin:
    """Guarded callbacks, :attr:`faults`, /diagnostics and the duplicate-name check, for the
    rclpy node class it precedes in the bases (``class X(GuardMixin, Node)``)."""

    def __init__(self, node_name: str, **node_options: Any) -> None:
        self.faults = FaultLog(_NodeLogger(self))  # type: ignore[arg-type]
        """This node's faults: warnings per cause, counts, the last fault, guard errors."""
        super().__init__(node_name, **node_options)  # type: ignore[call-arg]
        self._name_checks_left = NAME_CHECKS
        self._name_check = self.create_timer(NAME_CHECK_S, self._check_name)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

    def status_values(self) -> dict[str, str]:
        """A node's own counters for /diagnostics (overridden by nodes that have some)."""
        return {}

    def _publish_diagnostics(self) -> None:
        level, message = self.faults.status()
        values = {**self.faults.values(), **self.status_values()}
        status = DiagnosticStatus(
            level=LEVELS[level], name=f"reach_rl_ros: {self.get_fully_qualified_name()}",
            message=message[:200], hardware_id=self.get_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def create_subscription(self, msg_type: Any, topic: str, callback: Callable[..., Any],
                            *args: Any, **kwargs: Any) -> Any:
        return super().create_subscription(msg_type, topic, self.faults.guard(topic, callback),
                                           *args, **kwargs)

    def create_timer(self, timer_period_sec: float, callback: Callable[..., Any],
                     *args: Any, **kwargs: Any) -> Any:
        name = f"timer {getattr(callback, '__qualname__', callback)}"
        return super().create_timer(timer_period_sec, self.faults.guard(name, callback),
                                    *args, **kwargs)

    def create_service(self, srv_type: Any, srv_name: str, callback: Callable[..., Any],
                       *args: Any, **kwargs: Any) -> Any:
        guarded = self.faults.guard(f"service {srv_name}", callback)

        @functools.wraps(callback)
        def answer(request: Any, response: Any) -> Any:
            result = guarded(request, response)
            return response if result is None else result  # rclpy needs a response

        return super().create_service(srv_type, srv_name, answer, *args, **kwargs)

    def _check_name(self) -> None:
        """Warn when another node on the graph has this node's fully qualified name."""
        self._name_checks_left -= 1
        mine = (self.get_name(), self.get_namespace())
        same = sum(1 for entry in self.get_node_names_and_namespaces() if tuple(entry) == mine)
        if same > 1 or self._name_checks_left <= 0:
            self._name_check.cancel()
        if same > 1:
            fqn = self.get_fully_qualified_name()
            self.faults.warn("graph.node_name",
                             f"{same} nodes named {fqn} are on the graph: they share "
                             f"topics, parameters and services; give each its own name "
                             f"(--ros-args -r __node:=NAME) or namespace")


class GuardedNode(GuardMixin, Node):
    """An rclpy Node with guarded callbacks, :attr:`faults` and the duplicate-name check."""


class GuardedLifecycleNode(GuardMixin, LifecycleNode):
    """A managed (lifecycle) rclpy node with the same guard, faults and /diagnostics."""

    def guard_transition(self, name: str, work: Callable[[], TransitionCallbackReturn | None]
                         ) -> TransitionCallbackReturn:
        """Run a transition's ``work`` guarded: its return (None: SUCCESS), or ERROR after
        an unexpected exception (logged with its traceback and counted in :attr:`faults`)."""
        def run() -> Any:
            result = work()
            return TransitionCallbackReturn.SUCCESS if result is None else result

        result = self.faults.guard(f"lifecycle {name}", run)()
        return TransitionCallbackReturn.ERROR if result is None else result

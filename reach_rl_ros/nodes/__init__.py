"""The ROS 2 nodes (rclpy): thin translations between messages and the ROS-free core.

Shared here: the QoS of states and commands (INTERFACES.md) and :func:`run`, the ``main`` of
every node (init, spin, clean shutdown on Ctrl-C/SIGINT/SIGTERM, exit code).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .parameters import ParameterStartupError

STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE)
"""Joint states, arm parameter states and commands: reliable, keep-last 10."""
SPIN_TIMEOUT_S = 0.1
"""Longest wait in one spin step: how quickly a stop request is noticed when idle."""


def run(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node and spin it until asked to stop: 0 on a clean stop (Ctrl-C, SIGINT,
    SIGTERM, rclpy shutdown), 1 when it cannot start with its parameters.

    SIGINT and SIGTERM only set a flag that the spin loop checks between callbacks. rclpy's
    own handlers (not installed) would shut the context down while a callback may still be
    publishing, and Python's default SIGINT handler raises KeyboardInterrupt anywhere, even
    inside rclpy taking a message: either way the node died with a traceback now and then.
    """
    stop = threading.Event()

    def request_stop(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    node: Node | None = None
    executor = SingleThreadedExecutor()
    code = 0
    try:
        node = factory()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            # A bounded wait: Python runs the signal handler only once rcl's wait returns.
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ParameterStartupError:
        code = 1  # already logged by the node
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()  # the learner saves its weights here
        rclpy.try_shutdown()
    return code

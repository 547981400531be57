"""The ROS 2 nodes (rclpy): thin translations between messages and the ROS-free core.

Shared here: the QoS of states and commands (INTERFACES.md), :func:`make_executor` (the
executor that spins them) and :func:`run`, the ``main`` of every node (init, spin, clean
shutdown on Ctrl-C/SIGINT/SIGTERM, exit code).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import threading
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from reach_rl_ros.nodes.parameters import ParameterStartupError

STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE)
"""Joint states, arm parameter states and commands: reliable, keep-last 10."""
DESCRIPTION_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""robot_description: latched as robot_state_publisher's (reliable, transient local, depth 1),
so a subscriber that comes later still gets it."""
SPIN_TIMEOUT_S = 0.1
"""Longest wait in one spin step: how quickly a stop request is noticed when idle."""
EXECUTOR_ENV = "REACH_RL_ROS_EXECUTOR"
"""Environment variable choosing the nodes' executor: ``events`` (default) or ``single``."""


def header_stamp(header: object) -> tuple[int, int]:
    """A message header's stamp as a comparable (sec, nanosec)."""
    stamp = header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec), int(stamp.nanosec)


def executor_kind() -> str:
    """Which executor :func:`make_executor` builds: ``events`` or ``single``."""
    choice = os.environ.get(EXECUTOR_ENV, "events").strip().lower()
    if choice not in ("events", "single"):
        raise ValueError(f"{EXECUTOR_ENV}={choice!r}: expected 'events' or 'single'")
    if choice == "events" and importlib.util.find_spec("rclpy.experimental") is None:
        return "single"
    return choice


def make_executor(context: Context | None = None) -> Executor:
    """The executor the nodes spin: rclpy's C++ EventsExecutor when this rclpy has it, else
    the SingleThreadedExecutor (or when ``REACH_RL_ROS_EXECUTOR=single``).

    The loop through DDS is five message hops per arm command, and the Python executors
    rebuild their wait set on every ``spin_once``; the events executor gets DDS's callbacks
    instead and halves the cost of a hop (docs/BENCHMARKS.md, bench/bench_dds_hop.py). It is in
    ``rclpy.experimental`` since rclpy 7.1.4 on Jazzy (older installs fall back).
    """
    if executor_kind() == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node and spin it until asked to stop: 0 on a clean stop (Ctrl-C, SIGINT,
    SIGTERM, rclpy shutdown), 1 when it cannot start with its parameters.

    SIGINT and SIGTERM only set a flag that the spin loop checks between callbacks. rclpy's
    own handlers (not installed) would shut the context down while a callback may still be
    publishing, and Python's default SIGINT handler raises KeyboardInterrupt anywhere, even
    inside rclpy taking a message: either way the node died with a traceback now and then.
    Both executors (:func:`make_executor`) run callbacks in this thread, so the flag is seen
    after the callback in progress, and the context is still up for ``destroy_node``.
    """
    stop = threading.Event()

    def request_stop(signum: int, frame: object) -> None:
        stop.set()

    def handle_signals() -> None:
        signal.signal(signal.SIGINT, request_stop)
        signal.signal(signal.SIGTERM, request_stop)

    handle_signals()
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    node: Node | None = None
    executor = make_executor()
    # rclpy's newer events executors (rolling's source) take SIGINT/SIGTERM themselves and shut
    # the context down before destroy_node: ours win. A no-op with the rclpy 7.1.5 here.
    handle_signals()
    code = 0
    try:
        node = factory()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            # A bounded wait: Python runs the signal handler only when this thread runs Python
            # again, in the next callback or once the wait returns.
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

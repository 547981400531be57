"""The ROS 2 nodes (rclpy): thin translations between messages and the ROS-free core.

Shared here: the QoS of states and commands (INTERFACES.md) and :func:`run`, the ``main`` of
every node (init, spin, clean shutdown on Ctrl-C/SIGINT/SIGTERM, exit code).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from .parameters import ParameterStartupError

STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE)
"""Joint states, arm parameter states and commands: reliable, keep-last 10."""


def run(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node and spin it until shutdown: 0 on a clean stop (Ctrl-C, SIGINT,
    SIGTERM, rclpy shutdown), 1 when it cannot start with its parameters."""
    rclpy.init(args=None if args is None else list(args))
    node: Node | None = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
    except ParameterStartupError:
        code = 1  # already logged by the node
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code

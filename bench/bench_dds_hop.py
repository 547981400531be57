"""Micro-benchmark of one DDS message hop between two processes, per rclpy executor.

The learning loop through DDS is five hops per arm command, so the cost of one hop (publish,
DDS delivery, the executor waking up and taking the message, the Python callback) bounds its
rate. Here a ``ping`` process and a ``pong`` process bounce a Float64MultiArray on the topics
and QoS the nodes use (reliable, keep-last 10), both spinning the way
:func:`reach_rl_ros.nodes.run` does (a bounded ``spin_once`` loop) with a 100 Hz timer beside
the subscription, as arm_sim and the learner have. One round trip is two hops.

    python bench/bench_dds_hop.py                          # both executors, 3 runs each
    python bench/bench_dds_hop.py --executor events --runs 1
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
from typing import Any

EXECUTORS = ("single", "events")
DOMAIN = 92


def make_executor(kind: str, context: Any) -> Any:
    """The executor under test, on ``context``."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def serve(kind: str, sub_topic: str, pub_topic: str, rounds: int, warmup: int,
          domain: int) -> float | None:
    """Spin a node that answers every message on ``sub_topic`` on ``pub_topic``. The ping side
    (``rounds`` > 0) starts the exchange and returns the seconds of ``rounds`` round trips after
    ``warmup`` ones; the pong side answers until SIGINT/SIGTERM and returns None."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64MultiArray

    from reach_rl_ros.nodes import SPIN_TIMEOUT_S, STATE_QOS

    stop = [False]

    def request_stop(signum: int, frame: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    context = Context()
    rclpy.init(context=context, domain_id=domain,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f"hop_{sub_topic}", context=context)
    pub = node.create_publisher(Float64MultiArray, pub_topic, STATE_QOS)
    data = [0.1, 0.2, 0.3, 0.4]
    count = [0]
    marks: dict[str, float] = {}

    def on_message(msg: Float64MultiArray) -> None:
        count[0] += 1
        if rounds and count[0] == warmup:
            marks["start"] = time.perf_counter()
        if rounds and count[0] == warmup + rounds:
            marks["end"] = time.perf_counter()
            stop[0] = True
            return
        pub.publish(Float64MultiArray(data=list(msg.data)))

    node.create_subscription(Float64MultiArray, sub_topic, on_message, STATE_QOS)
    node.create_timer(0.01, lambda: None)
    executor = make_executor(kind, context)
    signal.signal(signal.SIGINT, request_stop)  # the events executor installs its own
    signal.signal(signal.SIGTERM, request_stop)
    executor.add_node(node)
    try:
        if rounds:
            deadline = time.monotonic() + 30.0
            while pub.get_subscription_count() == 0 or node.count_publishers(sub_topic) == 0:
                executor.spin_once(timeout_sec=0.05)
                if time.monotonic() > deadline:
                    raise RuntimeError("pong did not appear")
            time.sleep(0.5)
            pub.publish(Float64MultiArray(data=data))
        while not stop[0] and context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if rounds:
        return marks["end"] - marks["start"]
    return None


def measure(kind: str, rounds: int, warmup: int, domain: int) -> float:
    """Microseconds per hop for ``kind`` (both processes on that executor)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    pong = subprocess.Popen([sys.executable, __file__, "--pong", "--executor", kind,
                             "--domain", str(domain)], env=env)
    try:
        seconds = serve(kind, "pong", "ping", rounds, warmup, domain)
    finally:
        pong.send_signal(signal.SIGINT)
        code = pong.wait(timeout=20)
    if code != 0:
        raise RuntimeError(f"pong exited with {code}")
    assert seconds is not None
    return seconds / (2 * rounds) * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--executor", choices=(*EXECUTORS, "both"), default="both")
    parser.add_argument("--rounds", type=int, default=5000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--domain", type=int, default=DOMAIN)
    parser.add_argument("--pong", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.pong:
        serve(args.executor, "ping", "pong", 0, 0, args.domain)
        return 0
    kinds = EXECUTORS if args.executor == "both" else (args.executor,)
    results: dict[str, list[float]] = {k: [] for k in kinds}
    for _ in range(args.runs):
        for kind in kinds:  # interleaved, so load changes hit both alike
            results[kind].append(measure(kind, args.rounds, args.warmup, args.domain))
    print(f"one DDS hop (Float64MultiArray, reliable keep-last 10, 100 Hz timer beside), "
          f"{args.rounds} round trips per run")
    for kind, hops in results.items():
        print(f"{kind:7s} µs/hop: {' '.join(f'{h:6.0f}' for h in hops)}   "
              f"median {statistics.median(hops):6.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

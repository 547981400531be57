"""Test helpers for ROS graphs: nodes in their own processes, and a probe node to talk to them.

Not a test module. The ``graph`` fixture (test/conftest.py) gives a test a :class:`RosGraph`::

    def test_x(graph: RosGraph) -> None:
        sim = graph.start("arm_sim", params={"max_joint_speed": 1.0})
        states = graph.probe.subscribe(JointState, "joint_states")
        assert graph.probe.spin_until(lambda: states.messages, timeout=10.0)

Every graph gets its own ROS domain id (a session counter from 60, or from
``REACH_RL_ROS_TEST_DOMAIN``; ids stay <= 101), and discovery is limited to localhost, so
tests do not hear each other or the network. Node logs go to ``<tmp>/<node>.log``, and the
nodes' ROS home (their default weights folders) is ``<tmp>/ros_home``, never ``~/.ros``; on exit
each node gets SIGINT and must exit with 0 (unless the test body failed already).

``graph.fast_simulation()`` before starting nodes runs the graph in sim time: arm_sim
publishes /clock at :data:`FAST_REAL_TIME_FACTOR` × wall time and every node gets
``use_sim_time:=true``, so the arm moves at its URDF velocity limits (in sim time) and the
learning still runs fast; the learner's timeouts are scaled by the same factor, so that in
wall time they leave the other processes as long a turn as at 1x.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile

from reach_rl_ros.config.nodes import LearnerNodeConfig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
MAX_DOMAIN_ID = 101
FAST_REAL_TIME_FACTOR = 5.0
"""Sim seconds per wall second of :meth:`RosGraph.fast_simulation`: with every node in a
process of its own on two cores, what a node's turn on the CPU costs in wall time must stay
well inside the sim-time waits (the coach's 0.5 s answer time: 100 ms of wall time here)."""
FAST_STATE_RATE_HZ = 50.0
"""arm_sim's joint_states and the kinematics node's command stream in fast simulation (per
sim second): half the defaults, so that the processes keep up with the faster clock."""
_domains = itertools.count(int(os.environ.get("REACH_RL_ROS_TEST_DOMAIN", "60")))
NODE_MODULES = {"arm_sim": "reach_rl_ros.nodes.arm_sim",
                "kinematics": "reach_rl_ros.nodes.kinematics_node",
                "learner": "reach_rl_ros.nodes.learner_node",
                "coach": "reach_rl_ros.nodes.coach_node"}
"""Executable (= node) name → module, for ``python -m``; others may be given as modules."""


def target_pose(position: Sequence[float], frame: str = "base_link") -> Any:
    """A geometry_msgs/PoseStamped at ``position`` (metres) in ``frame``, as a user sends it
    on target_pose."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position)
    msg.pose.orientation.w = 1.0
    return msg


def next_domain_id() -> int:
    """A ROS domain id not used before in this test session."""
    domain = next(_domains)
    assert domain <= MAX_DOMAIN_ID, "out of ROS domain ids for this session"
    return domain


def ros_value(value: Any) -> str:
    """A Python value as the text of ``-p name:=value`` (floats keep their point)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    return repr(value)


def installed_executable(name: str) -> Path:
    """The node's console script installed beside this Python (``pip install -e .`` puts it in
    .venv/bin; a colcon install in lib/reach_rl_ros): what ``ros2 run`` would start."""
    exe = Path(sys.executable).parent / name
    assert exe.is_file() and os.access(exe, os.X_OK), (
        f"{exe} is not installed: run scripts/bootstrap.sh (it installs the package)")
    return exe


class NodeProcess:
    """One node run by its installed executable (or ``python -m <module>`` when a module is
    given) with ``--ros-args ...``, its log in a file."""

    def __init__(self, name: str, domain_id: int, log_dir: Path, *,
                 params_file: Path | None = None, params: Mapping[str, Any] | None = None,
                 module: str | None = None, namespace: str = "") -> None:
        self.name = name
        self.namespace = namespace
        self.fqn = f"{namespace.rstrip('/')}/{name}"
        """The node's fully qualified name (``/robot1/learner``) when it keeps its name."""
        self.module = module or NODE_MODULES[name]
        flat = "_".join(p for p in namespace.split("/") if p)
        self.log_path = log_dir / (f"{flat}_{name}.log" if flat else f"{name}.log")
        if module is None:
            args = [str(installed_executable(name)), "--ros-args"]
        else:
            args = [sys.executable, "-m", module, "--ros-args"]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        for key, value in (params or {}).items():
            args += ["-p", f"{key}:={ros_value(value)}"]
        self.args = args
        env = dict(os.environ)
        env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   ROS_LOG_DIR=str(log_dir / "ros_log"), ROS_HOME=str(log_dir / "ros_home"),
                   PYTHONUNBUFFERED="1",
                   RCUTILS_LOGGING_BUFFERED_STREAM="0", RCUTILS_COLORIZED_OUTPUT="0")
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(args, cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                                            stdout=log, stderr=subprocess.STDOUT)

    @property
    def running(self) -> bool:
        return self.process.poll() is None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for_log(self, text: str, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.log():
                return True
            time.sleep(0.05)
        return text in self.log()

    def wait(self, timeout: float = 15.0) -> int:
        """Wait for the process to end by itself; its exit code."""
        return self.process.wait(timeout=timeout)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (as Ctrl-C), then wait; SIGKILL after ``timeout``. The exit code."""
        if self.running:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            return -signal.SIGKILL

    def describe(self) -> str:
        return f"{' '.join(self.args)}\n--- {self.log_path} ---\n{self.log()}"


class Inbox:
    """Messages received on one subscription, newest last."""

    def __init__(self) -> None:
        self.messages: list[Any] = []

    def __call__(self, msg: Any) -> None:
        self.messages.append(msg)

    def __len__(self) -> int:
        return len(self.messages)

    @property
    def last(self) -> Any:
        return self.messages[-1]

    def clear(self) -> None:
        self.messages.clear()


class Probe:
    """A test-side node in its own rclpy context on a given domain."""

    def __init__(self, domain_id: int, name: str = "probe") -> None:
        self.context = Context()
        saved = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # read by rcl_init
        try:
            rclpy.init(args=["--ros-args", "--disable-external-lib-logs"],
                       context=self.context, domain_id=domain_id)
        finally:
            if saved is None:
                del os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = saved
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._param_clients: dict[str, AsyncParameterClient] = {}
        self._triggers: dict[str, Any] = {}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # -- spinning ---------------------------------------------------------------------------
    def spin_until(self, predicate: Callable[[], Any], timeout: float) -> bool:
        """Spin until ``predicate()`` is true (then True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(0.02, remaining))

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    # -- topics -----------------------------------------------------------------------------
    def subscribe(self, msg_type: type, topic: str, qos: QoSProfile | int = 10) -> Inbox:
        inbox = Inbox()
        self.node.create_subscription(msg_type, topic, inbox, qos)
        return inbox

    def publisher(self, msg_type: type, topic: str, qos: QoSProfile | int = 10) -> Publisher:
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_for_subscribers(self, publisher: Publisher, timeout: float = 10.0,
                             count: int = 1) -> bool:
        """Whether ``count`` subscribers matched (messages sent before are lost)."""
        return self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_publishers(self, topic: str, timeout: float = 10.0, count: int = 1) -> bool:
        return self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout)

    # -- parameters -------------------------------------------------------------------------
    def _client(self, node_name: str, timeout: float) -> AsyncParameterClient:
        client = self._param_clients.get(node_name)
        if client is None:
            client = AsyncParameterClient(self.node, node_name)
            self._param_clients[node_name] = client
        assert self.spin_until(client.services_are_ready, timeout), \
            f"parameter services of {node_name} did not appear"
        return client

    def _call(self, future: Any, timeout: float) -> Any:
        assert self.spin_until(future.done, timeout), "parameter service call timed out"
        return future.result()

    def trigger(self, service: str, timeout: float = 10.0) -> tuple[bool, str]:
        """Call a std_srvs/Trigger service: (success, message)."""
        from std_srvs.srv import Trigger

        client = self._triggers.get(service)
        if client is None:
            client = self.node.create_client(Trigger, service)
            self._triggers[service] = client
        assert self.spin_until(client.service_is_ready, timeout), f"{service} did not appear"
        response = self._call(client.call_async(Trigger.Request()), timeout)
        return bool(response.success), str(response.message)

    def set_parameters(self, node_name: str, values: Mapping[str, Any],
                       timeout: float = 10.0) -> list[SetParametersResult]:
        """Set parameters through the node's ``set_parameters`` service; one result each."""
        client = self._client(node_name, timeout)
        params = [Parameter(name, value=value) for name, value in values.items()]
        return list(self._call(client.set_parameters(params), timeout).results)

    def get_parameters(self, node_name: str, names: Sequence[str],
                       timeout: float = 10.0) -> dict[str, Any]:
        client = self._client(node_name, timeout)
        response = self._call(client.get_parameters(list(names)), timeout)
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, response.values)}


class RosGraph:
    """A domain of its own: node processes started on demand and one probe node."""

    def __init__(self, tmp_path: Path, domain_id: int | None = None) -> None:
        self.domain_id = next_domain_id() if domain_id is None else domain_id
        self.log_dir = tmp_path
        self.nodes: list[NodeProcess] = []
        self._stack = ExitStack()
        self.probe: Probe
        self.real_time_factor: float | None = None
        """Set by :meth:`fast_simulation`: nodes started after it run in sim time."""

    def fast_simulation(self, real_time_factor: float = FAST_REAL_TIME_FACTOR) -> None:
        """Start the following nodes in sim time: arm_sim publishes /clock at
        ``real_time_factor``, every node has use_sim_time (explicit params still win)."""
        self.real_time_factor = real_time_factor

    def sim_params(self, name: str) -> dict[str, Any]:
        if self.real_time_factor is None:
            return {}
        extra: dict[str, Any] = {"use_sim_time": True}
        if name == "arm_sim":
            extra.update(publish_clock=True, real_time_factor=self.real_time_factor,
                         rate_hz=FAST_STATE_RATE_HZ)
        elif name == "kinematics":
            extra.update(command_rate_hz=FAST_STATE_RATE_HZ)
        elif name == "learner":
            # the learner's timeouts are margins for the other processes' turns on the CPU,
            # which take wall time: scaled with the clock, a descheduled node is as late by
            # them as at 1x (at 5x, the defaults would give a stalled kinematics node 0.4 s)
            timeouts = LearnerNodeConfig()
            extra.update({
                "step_timeout_s": timeouts.step_timeout_s * self.real_time_factor,
                "coaching.coach_timeout_s":
                    timeouts.coaching.coach_timeout_s * self.real_time_factor})
        return extra

    def __enter__(self) -> RosGraph:
        self.probe = Probe(self.domain_id)
        self._stack.callback(self.probe.close)
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        codes = [(node, node.stop()) for node in reversed(self.nodes)]
        self._stack.close()
        if exc_type is None:
            for node, code in codes:
                assert code == 0, f"{node.name} exited with {code}\n{node.describe()}"

    def start(self, name: str, *, params: Mapping[str, Any] | None = None,
              params_file: Path | None = None, use_config: bool = True,
              module: str | None = None, check_exit: bool = True,
              namespace: str = "") -> NodeProcess:
        """Start a node with ``params_file`` (default: ``config/<name>.yaml`` unless not
        ``use_config``) and ``-p`` overrides, in ``namespace`` (``/robot1``: ``-r __ns:=``, so
        its relative topics, services and name move there). With ``check_exit`` it must exit
        with 0 when the graph closes (after SIGINT)."""
        if params_file is None and use_config:
            params_file = CONFIG / f"{name}.yaml"
        params = {**self.sim_params(name), **(params or {})}
        node = NodeProcess(name, self.domain_id, self.log_dir, params_file=params_file,
                           params=params, module=module, namespace=namespace)
        if check_exit:
            self.nodes.append(node)
        else:
            self._stack.callback(node.stop)
        return node

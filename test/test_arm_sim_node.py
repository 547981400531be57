"""The arm_sim node in its own process, driven from a probe node; and its parameter helper."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph import Inbox, Probe, RosGraph, next_domain_id
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from reach_rl_ros.config import ConfigError, armar3_joint_names
from reach_rl_ros.config.ros_parameters import param
from reach_rl_ros.node_logic.arm_sim import MAX_CLOCK_TICK_NS, sim_clock_advance
from reach_rl_ros.nodes.parameters import ConfigParameters, ParameterStartupError
from reach_rl_ros.robot.joint_motion import parse_urdf_joints

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
JOINTS = parse_urdf_joints((ROOT / "urdf" / "armar3.urdf").read_text())
ALL = [j.name for j in JOINTS]
RIGHT = list(armar3_joint_names("right"))
LIMITS = {j.name: (j.lower, j.upper) for j in JOINTS}
COMMANDS = "forward_position_controller/commands"



def positions(msg: JointState, names: list[str]) -> np.ndarray:
    index = {n: i for i, n in enumerate(msg.name)}
    return np.array([msg.position[index[n]] for n in names])


def stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def move_to(probe: Probe, states: Inbox, goal: np.ndarray, timeout: float) -> bool:
    """Command the right arm to ``goal``; ``states`` then holds the joint states from the
    command until the arm is there (True) or ``timeout`` s passed (False)."""
    commands = probe.publisher(Float64MultiArray, COMMANDS)
    assert probe.wait_for_subscribers(commands)
    states.clear()
    commands.publish(Float64MultiArray(data=goal.tolist()))
    return probe.spin_until(
        lambda: len(states) and np.allclose(positions(states.last, RIGHT), goal, atol=1e-12),
        timeout)


def test_states_commands_clamping_and_bad_commands(graph: RosGraph) -> None:
    # states, clamping and dropping, not motion: commands are reached at once (the motion at
    # the URDF velocity limits is test_parameters_at_startup_and_run_time's)
    sim = graph.start("arm_sim", params={"instant_motion_simulation_only": True})
    probe = graph.probe
    states = probe.subscribe(JointState, "joint_states")
    assert probe.spin_until(lambda: len(states) > 0, 15.0), sim.describe()
    first = states.last
    assert sorted(first.name) == sorted(ALL) and len(first.position) == 14
    assert not any(first.position) and stamp(first) > 0.0

    states.clear()
    probe.spin_for(1.0)
    assert 60 <= len(states) <= 140, f"{len(states)} joint_states in 1 s at 100 Hz"
    stamps = [stamp(m) for m in states.messages]
    assert all(b > a for a, b in itertools.pairwise(stamps))

    commands = probe.publisher(Float64MultiArray, COMMANDS)
    assert probe.wait_for_subscribers(commands)
    goal = [0.3, 0.2, -0.3, -0.5, 0.4, 0.1, -0.1]
    commands.publish(Float64MultiArray(data=goal))
    assert probe.spin_until(
        lambda: np.allclose(positions(states.last, RIGHT), goal, atol=0.0), 1.0)
    assert not positions(states.last, [n for n in ALL if n not in RIGHT]).any()

    beyond = [*goal[:3], 3.0, *goal[4:]]  # the elbow's upper limit is 0.96 rad
    commands.publish(Float64MultiArray(data=beyond))
    upper = LIMITS["right_elbow_joint"][1]
    assert probe.spin_until(
        lambda: positions(states.last, ["right_elbow_joint"])[0] == upper, 1.0)
    assert sim.wait_for_log("right_elbow_joint: 3.0000 rad is 2.0401 rad")
    assert "clamped" in sim.log()

    held = positions(states.last, RIGHT)
    for bad in ([0.1] * 6, [0.1] * 8, [math.nan] + [0.1] * 6, []):
        commands.publish(Float64MultiArray(data=bad))
    states.clear()
    # still publishing (a count, not a rate: the rate is the timer's, and a loaded machine
    # may stall it for a moment)
    assert probe.spin_until(lambda: len(states) > 10, 5.0)
    assert all(np.array_equal(positions(m, RIGHT), held) for m in states.messages)
    assert sim.wait_for_log("dropped command")
    assert "expected 7 values" in sim.log()
    commands.publish(Float64MultiArray(data=[0.0] * 7))  # and it still obeys
    assert probe.spin_until(lambda: not positions(states.last, RIGHT).any(), 1.0)
    assert sim.running


def test_parameters_at_startup_and_run_time(graph: RosGraph) -> None:
    initial_deg = [1.0 * i for i in range(14)]
    sim = graph.start("arm_sim", params={"initial_positions_deg": initial_deg,
                                         "rate_hz": 50.0})
    probe = graph.probe
    states = probe.subscribe(JointState, "joint_states")
    assert probe.spin_until(lambda: len(states) > 0, 15.0), sim.describe()
    assert np.allclose(positions(states.last, ALL), np.radians(initial_deg), atol=1e-12)

    refused = {"rate_hz": -1.0, "max_joint_speed": -2.0, "urdf_path": "/x.urdf",
               "publish_on_command": 1}
    for name, value in refused.items():
        (result,) = probe.set_parameters("arm_sim", {name: value})
        assert not result.successful, name
        assert result.reason, name
    reasons = [probe.set_parameters("arm_sim", {n: v})[0].reason for n, v in refused.items()]
    assert "rate_hz" in reasons[0] and "max_joint_speed" in reasons[1]
    assert "read-only" in reasons[2] and "type" in reasons[3].lower()
    assert probe.get_parameters("arm_sim", ["rate_hz"]) == {"rate_hz": 50.0}

    (result,) = probe.set_parameters("arm_sim", {"rate_hz": 20.0})
    assert result.successful, result.reason
    probe.spin_for(0.2)
    states.clear()
    probe.spin_for(1.0)
    assert 12 <= len(states) <= 30, f"{len(states)} joint_states in 1 s at 20 Hz"

    results = probe.set_parameters("arm_sim", {"max_joint_speed": 1.0, "rate_hz": 100.0})
    assert all(r.successful for r in results), [r.reason for r in results]
    start = positions(states.last, RIGHT)
    goal = start + np.array([0.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    assert move_to(probe, states, goal, 3.0)
    trace = [(stamp(m), positions(m, RIGHT)[3]) for m in states.messages]
    moving = [t for t, q in trace if start[3] - 1e-9 > q > goal[3] + 1e-9]
    assert len(moving) >= 20, "the elbow should take about 0.5 s at 1 rad/s"
    duration = trace[-1][0] - trace[0][0]
    assert duration >= 0.4, duration
    for (t0, q0), (t1, q1) in itertools.pairwise(trace):
        assert abs(q1 - q0) <= 1.0 * (t1 - t0) * 1.5 + 2e-3  # stamps jitter a little

    assert sim.running


def test_fast_simulation_publishes_clock_and_moves_within_the_limits_in_sim_time(
        graph: RosGraph) -> None:
    """publish_clock: /clock runs real_time_factor times faster than wall time, joint_states
    are stamped in it, and the arm moves no faster than the URDF limits in that time."""
    sim = graph.start("arm_sim", params={"publish_clock": True, "real_time_factor": 5.0,
                                         "use_sim_time": True})
    probe = graph.probe
    clock = probe.subscribe(Clock, "/clock")
    states = probe.subscribe(JointState, "joint_states")
    assert probe.spin_until(lambda: len(clock) > 0 and len(states) > 0, 15.0), sim.describe()
    wall0, sim0 = time.monotonic(), clock.last.clock.sec + 1e-9 * clock.last.clock.nanosec
    probe.spin_for(1.0)
    wall = time.monotonic() - wall0
    ratio = (clock.last.clock.sec + 1e-9 * clock.last.clock.nanosec - sim0) / wall
    assert 3.5 <= ratio <= 6.0, f"sim time ran {ratio:.2f} x wall time, asked for 5"
    velocity = {j.name: j.velocity for j in JOINTS}
    start = positions(states.last, RIGHT)
    goal = np.clip(start + np.array([0.6, -0.6, 0.6, -0.9, 0.0, 0.0, 0.0]),
                   [LIMITS[n][0] for n in RIGHT], [LIMITS[n][1] for n in RIGHT])
    assert move_to(probe, states, goal, 5.0), sim.describe()
    trace = [(stamp(m), positions(m, RIGHT)) for m in states.messages]
    limits = np.array([velocity[n] for n in RIGHT])
    for (t0, q0), (t1, q1) in itertools.pairwise(trace):
        assert np.all(np.abs(q1 - q0) <= limits * (t1 - t0) * (1 + 1e-6) + 1e-9), (t1 - t0)
    slowest = float(np.max(np.abs(goal - start) / limits))
    assert trace[-1][0] - trace[0][0] >= 0.9 * slowest  # in sim time, the URDF's pace
    assert sim.running


def test_a_late_clock_tick_slows_sim_time_rather_than_jumping_it() -> None:
    """Ticks on time advance sim time by real_time_factor × the wall time; a tick after a
    stall counts MAX_CLOCK_TICK_NS of it at most (and a clock going back, none)."""
    millisecond = 1_000_000
    assert sim_clock_advance(millisecond, 5.0) == 5 * millisecond
    assert sim_clock_advance(MAX_CLOCK_TICK_NS, 10.0) == 10 * MAX_CLOCK_TICK_NS
    stalled = 700 * millisecond
    assert sim_clock_advance(stalled, 5.0) == 5 * MAX_CLOCK_TICK_NS < 5 * stalled
    assert sim_clock_advance(-millisecond, 5.0) == 0


def test_an_invalid_startup_parameter_exits_with_an_error(graph: RosGraph) -> None:
    bad = graph.start("arm_sim", params={"rate_hz": -1.0}, check_exit=False)
    assert bad.wait() == 1, bad.describe()
    assert "rate_hz" in bad.log() and "ERROR" in bad.log()
    wrong = graph.start("arm_sim", params={"joints": ["no_such_joint"]}, check_exit=False)
    assert wrong.wait() == 1, wrong.describe()
    assert "no_such_joint" in wrong.log()


# -- the parameter helper itself (arm_sim is its first user; the learner will nest sections) --

@dataclasses.dataclass(frozen=True)
class Section:
    step: float = param(1.0, "A step", range=(0.0, 10.0))
    count: int = param(3, "A count", range=(1, 5))
    names: tuple[str, ...] = ()
    weights: tuple[float, ...] = param((), "Writable empty default")

    def __post_init__(self) -> None:
        if self.step > self.count:
            raise ConfigError(f"section.step must not exceed section.count, got {self.step}")


@dataclasses.dataclass(frozen=True)
class Root:
    file: str = param("", "Fixed at startup", read_only=True)
    section: Section = dataclasses.field(default_factory=Section)


@contextmanager
def helper_node(overrides: list[Parameter]) -> Iterator[Node]:
    context = Context()
    rclpy.init(args=["--ros-args", "--disable-external-lib-logs"], context=context,
               domain_id=next_domain_id())
    node = rclpy.create_node("helper", context=context, parameter_overrides=overrides)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_parameter_helper_declares_validates_and_notifies() -> None:
    seen: list[tuple[Root, frozenset[str]]] = []
    with helper_node([Parameter("section.count", value=4)]) as node:
        params = ConfigParameters(node, Root(), on_change=lambda c, n: seen.append((c, n)))
        assert [s.name for s in params.specs] == ["file", "section.step", "section.count",
                                                  "section.names", "section.weights"]
        assert params.config.section.count == 4  # the startup override
        step = node.describe_parameter("section.step")
        assert step.type == Parameter.Type.DOUBLE.value and step.description == "A step"
        assert (step.floating_point_range[0].from_value,
                step.floating_point_range[0].to_value) == (0.0, 10.0)
        assert node.describe_parameter("section.count").integer_range[0].to_value == 5
        assert node.describe_parameter("file").read_only
        weights = node.get_parameter("section.weights")
        assert weights.type_ == Parameter.Type.DOUBLE_ARRAY and list(weights.value) == []
        names = node.describe_parameter("section.names")
        assert names.type == Parameter.Type.STRING_ARRAY.value

        (result,) = node.set_parameters([Parameter("section.step", value=4.5)])
        assert not result.successful and "must not exceed section.count" in result.reason
        (result,) = node.set_parameters([Parameter("section.step", value=11.0)])
        assert not result.successful and "out of range" in result.reason
        (result,) = node.set_parameters([Parameter("file", value="x")])
        assert not result.successful and "read-only" in result.reason
        assert seen == [] and params.config == Root(section=Section(count=4))

        results = node.set_parameters([Parameter("section.step", value=2.5),
                                       Parameter("section.weights", value=[1.0, 2.0])])
        assert all(r.successful for r in results)
        assert params.config.section.step == 2.5
        assert params.config.section.weights == (1.0, 2.0)
        assert [names for _, names in seen] == [frozenset({"section.step"}),
                                               frozenset({"section.weights"})]
        assert params.get("section.weights") == (1.0, 2.0)


def test_the_parameter_helper_refuses_a_bad_startup_value() -> None:
    with helper_node([Parameter("section.step", value=5.0)]) as node, \
            pytest.raises(ParameterStartupError, match=r"must not exceed section\.count"):
        ConfigParameters(node, Root())
    with helper_node([Parameter("section.step", value=2)]) as node, \
            pytest.raises(ParameterStartupError, match="must be a double"):
        ConfigParameters(node, Root())

"""Fuzz: the coach takes anything on its topics and keeps coaching.

The fast part drives the node's logic without ROS (:class:`CoachTopics` over a
:class:`CoachLoop`) with Hypothesis-drawn target_pose and arm_parameter_states messages (NaN,
±inf, 1e308, 1e155, subnormals, empty and wrong-length arrays, unknown and repeated joint
names, wrong frames, stale, future and impossible stamps). Throughout: an entry point returns
or raises InputError, nothing else; every step sent is 4 finite radians no longer than the
step length; afterwards a valid target and state get the teacher's step. The slow part sends
a burst of bad messages to a coach process over DDS, with a second coach of the same name.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rosgraph
from hypothesis import given
from hypothesis import strategies as st
from test_fuzz_learner import NASTY, arrays, frames, joint_names, number, points, stamps

from reach_rl_ros.config.components import Armar3Config
from reach_rl_ros.config.nodes import CoachNodeConfig
from reach_rl_ros.node_logic.coach import CoachLoop, CoachTopics
from reach_rl_ros.node_logic.inputs import InputError
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES

CONFIG = CoachNodeConfig()
TARGET = np.array(Armar3Config().target)
START = np.radians(Armar3Config().start_deg)
START_S = 1000.0
events = st.one_of(
    st.tuples(st.just("target"), frames, points),
    st.tuples(st.just("states"), joint_names, arrays, st.one_of(st.none(), stamps)),
    st.tuples(st.just("good_states"), st.lists(st.floats(-0.5, 0.5), min_size=4, max_size=4)),
    st.tuples(st.just("wait"), st.floats(0.0, 1.0)),
)


class Harness:
    def __init__(self, config: CoachNodeConfig = CONFIG) -> None:
        self.steps: list[np.ndarray] = []
        self.warnings: list[tuple[str, str]] = []
        self.loop = CoachLoop(config, self._step,
                              warn=lambda cause, text: self.warnings.append((cause, text)))
        self.topics = CoachTopics(self.loop)
        self.now = START_S
        self.dropped = 0
        self._length = config.step_length

    def _step(self, step: np.ndarray, stamp: Any) -> None:
        assert step.shape == (4,) and np.all(np.isfinite(step)), step
        units = self.loop.bounds.step_to_units(np.degrees(step))
        assert np.linalg.norm(units) <= self._length * (1 + 1e-9), units
        self.steps.append(step)

    def call(self, deliver: Any, *args: Any) -> Any:
        try:
            return deliver(*args)
        except InputError as exc:
            assert str(exc) and exc.cause.split(".")[0] in (
                "target_pose", "arm_parameter_states"), exc.cause
            self.dropped += 1
            return None

    def apply(self, event: tuple) -> None:
        kind, *args = event
        self.now += 0.001
        if kind == "target":
            self.call(self.topics.target_pose, args[0], args[1])
        elif kind == "states":
            self.call(self.topics.arm_parameter_states, args[0], args[1], args[2], self.now)
        elif kind == "good_states":
            self.call(self.topics.arm_parameter_states, list(PARAMETER_NAMES),
                      list(START + np.array(args[0])), None, self.now)
        else:
            self.now += args[0]

    def still_coaches(self) -> None:
        self.call(self.topics.target_pose, "base_link", tuple(TARGET))
        self.now += 1.0
        step = self.call(self.topics.arm_parameter_states, list(PARAMETER_NAMES), list(START),
                         (int(self.now), 0), self.now)
        assert step is not None
        reference = CoachLoop(self.loop.config)
        reference.set_target(TARGET)
        np.testing.assert_allclose(step, reference.step_radians(START))


@given(st.lists(events, max_size=40))
def test_any_messages_leave_the_coach_coaching(sequence: list) -> None:
    harness = Harness()
    harness.call(harness.topics.target_pose, "base_link", tuple(TARGET))
    for event in sequence:
        harness.apply(event)
    harness.still_coaches()


@given(st.tuples(number, number, number))
def test_a_target_is_taken_only_within_the_workspace(xyz: tuple) -> None:
    harness = Harness()
    harness.call(harness.topics.target_pose, "base_link", xyz)
    inside = all(math.isfinite(v) for v in xyz) and math.hypot(*xyz) <= CONFIG.workspace_radius_m
    assert (harness.loop.target is not None) == inside
    # any target it took it can coach toward (or says why not): states are answered or not
    harness.call(harness.topics.arm_parameter_states, list(PARAMETER_NAMES), list(START),
                 None, harness.now)
    harness.still_coaches()


def test_a_burst_of_thousands_of_bad_messages() -> None:
    rng = np.random.default_rng(5)
    harness = Harness()
    nasty = np.array(NASTY)
    for i in range(5000):
        values = rng.choice(nasty, size=int(rng.integers(0, 6)))
        if i % 2:
            harness.call(harness.topics.target_pose, ("base_link", "map")[i % 4 == 1], values)
        else:
            names = list(PARAMETER_NAMES)[:values.size] + (["forearm_yaw"] if i % 3 else [])
            harness.call(harness.topics.arm_parameter_states, names,
                         [*values, 0.0][:len(names)], (i, 10**9 + i), harness.now)
        harness.now += 1e-4
    assert harness.dropped >= 4900
    harness.still_coaches()


# -- over DDS ---------------------------------------------------------------------------------


@pytest.mark.ros
def test_a_coach_process_survives_a_burst_of_bad_messages(graph: rosgraph.RosGraph,
                                                          tmp_path: Path) -> None:
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from reach_rl_ros.nodes import STATE_QOS

    probe = graph.probe
    coach = graph.start("coach")
    target = probe.publisher(PoseStamped, "target_pose")
    states = probe.publisher(JointState, "arm_parameter_states", STATE_QOS)
    commands = probe.subscribe(Float64MultiArray, "coach_command", STATE_QOS)
    # the coach's own subscriptions, matched before the twin starts: a count the twin's made
    # would let the burst go out to a node that is then stopped (seen once in CI)
    assert probe.wait_for_subscribers(target, timeout=20.0), coach.describe()
    assert probe.wait_for_subscribers(states), coach.describe()
    (tmp_path / "twin").mkdir()
    twin = rosgraph.NodeProcess("coach", graph.domain_id, tmp_path / "twin",
                                params_file=rosgraph.CONFIG / "coach.yaml")  # the same name
    try:
        assert twin.wait_for_log("nodes named /coach are on the graph", timeout=15.0), \
            twin.describe()
    finally:
        assert twin.stop() == 0, twin.describe()

    rng = np.random.default_rng(3)
    nasty = np.array(NASTY)
    for i in range(1500):
        values = [float(v) for v in rng.choice(nasty, size=int(rng.integers(0, 6)))]
        if i % 2:
            xyz = [*values, 1e308, 1e155, math.nan][:3]
            target.publish(rosgraph.target_pose(xyz, frame=("base_link", "world")[i % 4 == 1]))
        else:
            msg = JointState()
            msg.name = list(PARAMETER_NAMES) + (["upper_arm_yaw"] if i % 3 == 0 else [])
            position = [0.1] * len(msg.name)
            if i % 4 == 0:
                position[:len(values)] = values[:len(msg.name)]
            msg.position = position
            msg.header.stamp.sec = 2**31 - 1 if i % 5 == 0 else 0
            states.publish(msg)
        if i % 100 == 0:
            probe.spin_for(0.01)

    assert coach.wait_for_log("workspace_radius_m", timeout=10.0), coach.describe()
    commands.clear()
    target.publish(rosgraph.target_pose(TARGET))
    good = JointState()
    good.name, good.position = list(PARAMETER_NAMES), [float(v) for v in START]
    expected = CoachLoop(CONFIG)
    expected.set_target(TARGET)

    def answered() -> bool:
        states.publish(good)
        probe.spin_for(0.05)
        return any(np.allclose(m.data, expected.step_radians(START)) for m in commands.messages)

    assert probe.spin_until(answered, timeout=10.0), coach.describe()
    assert coach.running
    log = coach.log()
    assert "unexpected" not in log, log
    for text in ("dropped target_pose", "dropped arm_parameter_states", "beyond ±4π",
                 "ahead of this node's clock"):
        assert text in log, (text, log)

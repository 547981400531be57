"""Fuzz: the learner takes anything on its topics and keeps learning.

The fast part drives the node's logic without ROS (:class:`LearnerTopics` over a
:class:`LearnerLoop`) with Hypothesis-drawn messages on every subscribed topic — NaN, ±inf,
1e308, 1e155, subnormals, empty and wrong-length arrays, unknown and repeated joint names,
wrong frames, stale, future and impossible stamps — mixed with an ideal arm answering the
learner's commands. Throughout: an entry point returns or raises InputError, nothing else; every
command is 4 finite radians inside the learner's box; afterwards a trial for a valid target
completes. The slow part sends a burst of bad messages to a learner process over DDS.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rosgraph
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.config.components import Armar3Config, KernelConfig, PathLimitConfig
from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.node_logic.inputs import InputError
from reach_rl_ros.node_logic.learner_loop import LearnerLoop, LearnerTopics
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES

SMALL = LearnerNodeConfig(seed=3, kernels=KernelConfig(count=2000),
                          path_limit=PathLimitConfig(initial=300))
TARGET = np.array(Armar3Config().target)
START_S = 1000.0  # the loop's clock at the start: stamps can be stale, current or ahead

NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e155, -1e155, 5e-324, -5e-324,
         2.2250738585072014e-308, 0.0, -0.0, 4 * math.pi + 1e-9, 1e6]
number = st.one_of(st.sampled_from(NASTY), st.floats(-3.0, 3.0),
                   st.floats(allow_nan=True, allow_infinity=True))
arrays = st.lists(number, max_size=7)
points = st.one_of(st.tuples(number, number, number), arrays)
frames = st.sampled_from(["base_link", "world", "", "map", "base_link ", "BASE_LINK", "/base_link"])
stamps = st.one_of(st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1)),
                   st.tuples(st.integers(0, 1100), st.integers(0, 999_999_999)),
                   st.just((0, 0)))
joint_names = st.lists(st.sampled_from([*PARAMETER_NAMES, "shoulder_1", "", "Upper_arm_yaw"]),
                       max_size=8)
events = st.one_of(
    st.tuples(st.just("target"), frames, points),
    st.tuples(st.just("hand"), frames, points, stamps),
    st.tuples(st.just("states"), joint_names, arrays, stamps),
    st.tuples(st.just("coach"), arrays, st.one_of(st.none(), stamps)),
    st.tuples(st.just("refused"), arrays),
    st.tuples(st.just("reached"), arrays, st.one_of(st.none(), stamps)),
    st.tuples(st.just("tick"), st.floats(0.0, 3.0)),
    st.tuples(st.just("arm"), st.floats(0.0, 1.0)),
    st.tuples(st.just("mode"), st.sampled_from(["learn", "exploit", "coached", "idle"])),
)


@pytest.fixture(scope="module")
def env() -> Armar3Arm:
    return Armar3Arm(Armar3Config())


class Harness:
    """A learner's topics logic with an ideal arm: every output checked as it is sent."""

    def __init__(self, env: Armar3Arm, config: LearnerNodeConfig = SMALL) -> None:
        self.env = env
        self.commands: list[np.ndarray] = []
        self.results: list[TrialResult] = []
        self.warnings: list[tuple[str, str]] = []
        self.loop = LearnerLoop(config, self._command, self.results.append,
                                warn=lambda cause, text: self.warnings.append((cause, text)))
        self.topics = LearnerTopics(self.loop)
        self.now = START_S
        self.state = np.radians(np.asarray(config.start_deg, dtype=float))
        self.dropped = 0
        low, high = np.radians(config.low_deg), np.radians(config.high_deg)
        self._box = (low - 1e-9, high + 1e-9)

    def _command(self, radians: np.ndarray) -> None:
        assert radians.shape == (4,) and np.all(np.isfinite(radians)), radians
        assert np.all((radians >= self._box[0]) & (radians <= self._box[1])), radians
        self.commands.append(radians)

    def call(self, deliver: Any, *args: Any) -> None:
        """One message: taken, or dropped with an InputError (anything else fails the test)."""
        try:
            deliver(*args)
        except InputError as exc:
            assert str(exc) and exc.cause.split(".")[0] in (
                "target_pose", "hand_pose", "arm_parameter_states", "coach_command",
                "arm_parameter_command_refused", "arm_parameter_command_reached"), exc.cause
            self.dropped += 1

    def stamp(self) -> tuple[int, int]:
        ns = round(self.now * 1e9)
        return ns // 10**9, ns % 10**9

    def measure(self) -> None:
        """The ideal arm's state: its hand_pose, then its arm_parameter_states (one stamp)."""
        units = self.env.config.to_units(np.degrees(self.state))
        hand = self.env.hand(units[None])[0]
        stamp = self.stamp()
        self.call(self.topics.hand_pose, "base_link", tuple(hand), stamp, self.now)
        self.call(self.topics.arm_parameter_states, list(PARAMETER_NAMES), list(self.state),
                  stamp, self.now)

    def arm_step(self) -> None:
        """The arm executes the oldest pending command (if it can) and reports its state."""
        if self.commands:
            wanted = self.commands.pop(0)
            units = self.env.config.to_units(np.degrees(wanted))
            inside = np.all((units >= 0.0) & (units <= 10000.0))
            here = self.env.config.to_units(np.degrees(self.state))
            if inside and self.env.feasible(units[None], here[None])[0]:
                self.state = wanted
                self.now += 0.001
                self.measure()
                self.call(self.topics.reached, list(wanted), self.stamp(), self.now)  # echo
        self.now += 0.001
        self.measure()

    def apply(self, event: tuple) -> None:
        kind, *args = event
        self.now += 0.001
        if kind == "target":
            self.call(self.topics.target_pose, args[0], args[1], self.now)
        elif kind == "hand":
            self.call(self.topics.hand_pose, args[0], args[1], args[2], self.now)
        elif kind == "states":
            self.call(self.topics.arm_parameter_states, args[0], args[1], args[2], self.now)
        elif kind == "coach":
            self.call(self.topics.coach_command, args[0], args[1], self.now)
        elif kind == "refused":
            self.call(self.topics.refused, args[0], self.now)
        elif kind == "reached":
            self.call(self.topics.reached, args[0], args[1], self.now)
        elif kind == "tick":
            self.now += args[0]
            self.loop.on_tick(self.now)
        elif kind == "arm":
            self.now += args[0]
            self.arm_step()
        else:
            self.set_mode(args[0])

    def set_mode(self, mode: str) -> None:
        self.loop.set_config(dataclasses.replace(self.loop.config, mode=mode), self.now)

    def complete_a_trial(self, target: np.ndarray = TARGET, budget: int = 5000) -> TrialResult:
        """Learn alone for a valid target until one trial ends (the arm answers every
        command; time passes when it has nothing to do)."""
        self.set_mode("learn")
        before = len(self.results)
        self.call(self.topics.target_pose, "base_link", tuple(target), self.now)
        self.measure()
        for _ in range(budget):
            if len(self.results) > before:
                return self.results[-1]
            if self.commands:
                self.arm_step()
            else:
                self.now += self.loop.config.settle_time_s + 0.001
                self.loop.on_tick(self.now)
                self.measure()
        raise AssertionError(f"no trial completed within {budget} arm steps")


@given(st.lists(events, max_size=40))
def test_any_messages_leave_the_learner_working(env: Armar3Arm, sequence: list) -> None:
    harness = Harness(env)
    harness.call(harness.topics.target_pose, "base_link", tuple(TARGET), harness.now)
    for event in sequence:
        harness.apply(event)
    result = harness.complete_a_trial()
    assert result.steps >= 1


@given(st.tuples(number, number, number))
def test_a_target_is_taken_only_within_the_workspace(env: Armar3Arm, xyz: tuple) -> None:
    harness = Harness(env)
    harness.call(harness.topics.target_pose, "base_link", xyz, harness.now)
    inside = all(math.isfinite(v) for v in xyz) and math.hypot(*xyz) <= SMALL.workspace_radius_m
    assert (harness.loop.target is not None) == inside
    if inside:
        assert harness.loop.agent.target.startswith("target@")
        assert len(harness.loop.agent.target) < 60  # no 1e308 key


@given(arrays, st.one_of(st.none(), stamps))
def test_coach_commands_in_coached_mode_are_bounded(env: Armar3Arm, data: list,
                                                    stamp: Any) -> None:
    harness = Harness(env, dataclasses.replace(SMALL, mode="coached"))
    harness.call(harness.topics.target_pose, "base_link", tuple(TARGET), harness.now)
    harness.arm_step()  # at the start posture: the coached trial waits for the coach
    harness.call(harness.topics.coach_command, data, stamp, harness.now)
    harness.arm_step()
    harness.loop.on_tick(harness.now + 5.0)
    assert harness.loop.agent.trial <= 1


def test_a_burst_of_thousands_of_bad_messages(env: Armar3Arm) -> None:
    """5000 messages of garbage on all topics, fast, then the learner completes a trial."""
    rng = np.random.default_rng(7)
    harness = Harness(env, dataclasses.replace(SMALL, mode="coached"))
    harness.call(harness.topics.target_pose, "base_link", tuple(TARGET), harness.now)
    nasty = np.array(NASTY)
    for i in range(5000):
        values = rng.choice(nasty, size=int(rng.integers(0, 6)))
        kind = i % 5
        if kind == 0:
            harness.call(harness.topics.target_pose, "base_link", values, harness.now)
        elif kind == 1:
            harness.call(harness.topics.hand_pose, "base_link", values, harness.stamp(),
                         harness.now)
        elif kind == 2:
            harness.call(harness.topics.arm_parameter_states, list(PARAMETER_NAMES)[:values.size],
                         values, harness.stamp(), harness.now)
        elif kind == 3:
            harness.call(harness.topics.coach_command, values, (2**31 - 1, 0), harness.now)
        else:
            harness.call(harness.topics.refused, values, harness.now)
        harness.now += 1e-4
    assert harness.dropped >= 4900
    assert harness.complete_a_trial().steps >= 1


# -- over DDS ---------------------------------------------------------------------------------


@pytest.mark.ros
def test_a_learner_process_survives_a_burst_of_bad_messages(graph: rosgraph.RosGraph,
                                                            tmp_path: Path) -> None:
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from reach_rl_ros.nodes import STATE_QOS

    params = tmp_path / "learner.yaml"
    params.write_text("learner:\n  ros__parameters:\n    lerning.learning_rate: 0.5\n"
                      "lerner:\n  ros__parameters:\n    seed: 1\n")
    probe = graph.probe
    learner = graph.start("learner", params_file=params,
                          params={"weights_dir": str(tmp_path), "weights_file": "w.npz",
                                  "mode": "coached", "coaching.coach_timeout_s": 0.05})
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command", STATE_QOS)
    target = probe.publisher(PoseStamped, "target_pose")
    hands = probe.publisher(PoseStamped, "hand_pose", STATE_QOS)
    states = probe.publisher(JointState, "arm_parameter_states", STATE_QOS)
    coach = probe.publisher(Float64MultiArray, "coach_command", STATE_QOS)
    refused = probe.publisher(Float64MultiArray, "arm_parameter_command_refused", STATE_QOS)
    for pub in (target, hands, states, coach, refused):
        assert probe.wait_for_subscribers(pub, timeout=20.0), learner.describe()
    target.publish(rosgraph.target_pose(TARGET))  # a valid target first, so steps are due
    assert probe.spin_until(lambda: commands.messages, timeout=10.0), learner.describe()

    rng = np.random.default_rng(11)
    nasty = np.array(NASTY)
    for i in range(1500):
        values = [float(v) for v in rng.choice(nasty, size=int(rng.integers(0, 6)))]
        xyz = ([*values, 1e+308, 1e+155, math.nan])[:3]
        kind = i % 5
        if kind == 0:
            target.publish(rosgraph.target_pose(xyz, frame=("base_link", "world")[i % 2]))
        elif kind == 1:
            hands.publish(rosgraph.target_pose(xyz))
        elif kind == 2:
            msg = JointState()
            msg.name = list(PARAMETER_NAMES) + (["upper_arm_yaw"] if i % 3 == 0 else [])
            msg.position = (values + [0.1] * 5)[:len(msg.name)]
            msg.position[0] = float(rng.choice(nasty))
            msg.header.stamp.nanosec = 4_000_000_000 if i % 7 == 0 else 0
            states.publish(msg)
        elif kind == 3:
            coach.publish(Float64MultiArray(data=(values + [1e155] * 4)[:4]))
        else:
            refused.publish(Float64MultiArray(data=values))
        if i % 100 == 0:
            probe.spin_for(0.01)

    # Alive and still working: a valid state at the start posture gets a step proposed.
    assert learner.wait_for_log("workspace_radius_m", timeout=10.0), learner.describe()
    target.publish(rosgraph.target_pose(TARGET))  # back to the valid target
    commands.clear()
    start = np.radians(SMALL.start_deg)
    hand = Armar3Arm(Armar3Config()).hand(Armar3Config().to_units(np.degrees(start))[None])[0]
    for sec in range(1, 40):
        msg = JointState()
        msg.header.stamp.sec = sec
        msg.name, msg.position = list(PARAMETER_NAMES), [float(v) for v in start]
        pose = rosgraph.target_pose(hand)
        pose.header.stamp.sec = sec
        hands.publish(pose)
        states.publish(msg)
        if probe.spin_until(lambda: any(not np.allclose(m.data, start) for m in commands.messages),
                            timeout=0.25):
            break
    steps = [np.array(m.data) for m in commands.messages if not np.allclose(m.data, start)]
    assert steps, learner.describe()
    assert all(s.shape == (4,) and np.all(np.isfinite(s)) for s in steps)
    assert probe.trigger("learner/reset")[0]
    assert learner.running
    log = learner.log()
    assert "unexpected" not in log, log
    for text in ("'lerning.learning_rate'", "did you mean 'learning.learning_rate'",
                 "section '/lerner'", "did you mean 'learner'", "coach_command",
                 "hand_pose", "beyond ±4π"):
        assert text in log, (text, log)

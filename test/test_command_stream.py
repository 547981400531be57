"""The kinematics node's safe commands without ROS: CommandStream with a fake clock."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.node_logic.command_stream import (
    ARRIVAL_STATES,
    MAX_TICKS_PER_STEP,
    ArrivalWatch,
    CommandStream,
    checked_limits,
    trajectory_time,
)
from reach_rl_ros.robot.joint_motion import parse_urdf_joints

RIGHT = ("right_shoulder_1_joint", "right_shoulder_2_joint", "right_upperarm_joint",
         "right_elbow_joint", "right_underarm_joint", "right_wrist_1_joint",
         "right_wrist_2_joint")
VELOCITY = {j.name: j.velocity for j in parse_urdf_joints(
    (Path(__file__).resolve().parents[1] / "urdf" / "armar3.urdf").read_text())}
LIMITS = np.array([VELOCITY[n] for n in RIGHT])
RELATIVE = 1e-9
"""Rounding allowed on a step's bound (relative)."""


def assert_within_limits(commands: list[tuple[float, np.ndarray]], speeds: np.ndarray) -> None:
    for (t0, q0), (t1, q1) in itertools.pairwise(commands):
        allowed = speeds * (t1 - t0)
        assert np.all(np.abs(q1 - q0) <= allowed * (1 + RELATIVE)), (t0, t1, q1 - q0, allowed)


def test_the_urdf_gives_the_velocity_limits() -> None:
    assert LIMITS.tolist() == [1.5, 1.5, 1.5, 1.5, 2.0, 2.0, 2.0]
    with pytest.raises(ValueError, match="right_elbow_joint"):
        checked_limits([1.5, 1.5, 1.5, math.inf, 2.0, 2.0, 2.0], RIGHT)


@pytest.mark.parametrize("scale", [1.0, 0.25])
def test_a_long_random_command_sequence_never_exceeds_the_limits(scale: float) -> None:
    rng = np.random.default_rng(7)
    rate = 100.0
    stream = CommandStream(LIMITS, scale, rate)
    now, sent = 0.0, []
    posture = np.zeros(7)
    goals = 0
    for _ in range(400):  # goals at random times, some before the last one was reached
        goal = rng.uniform(-1.5, 1.5, 7)
        stream.set_goal(goal, posture, now)
        goals += 1
        for _ in range(int(rng.integers(1, 120))):
            now += float(rng.choice([1 / rate, 0.5 / rate, 3 / rate, 0.0, 0.3]))  # jitter
            command = stream.tick(now)
            if command is not None:
                sent.append((now, command))
                posture = command
        if rng.random() < 0.05:
            now += 5.0  # a long pause: the next goal starts from the measured posture
    assert len(sent) > 10 * goals
    assert_within_limits(sent, LIMITS * scale)
    steps = [np.abs(b - a).max() for (_, a), (_, b) in itertools.pairwise(sent)]
    assert max(steps) <= LIMITS.max() * scale * MAX_TICKS_PER_STEP / rate * (1 + RELATIVE)


def test_a_goal_is_reached_exactly_and_joints_arrive_together() -> None:
    stream = CommandStream(LIMITS, 1.0, 100.0)
    goal = np.array([0.6, -0.3, 0.15, 0.9, 0.0, 0.2, -0.2])
    stream.set_goal(goal, np.zeros(7), 0.0)
    assert stream.tick(0.0) is None  # no time has passed
    out, t = [], 0.0
    while stream.active:
        t += 0.01
        q = stream.tick(t)
        assert q is not None
        out.append(q)
    assert np.array_equal(out[-1], goal)
    # the slowest joint (the elbow, 0.9 rad at 1.5 rad/s) decides: 0.6 s, 60 steps
    assert len(out) == math.ceil(trajectory_time(np.zeros(7), goal, LIMITS) / 0.01 - 1e-9)
    for q in out:  # on the straight line
        fraction = q[3] / goal[3]
        assert np.allclose(q, goal * fraction, atol=1e-12)
    assert stream.tick(t + 1.0) is None


def test_a_new_goal_continues_from_the_last_command() -> None:
    stream = CommandStream(LIMITS, 1.0, 100.0)
    stream.set_goal(np.full(7, 1.0), np.zeros(7), 0.0)
    first = stream.tick(0.01)
    assert first is not None
    stream.set_goal(np.full(7, -1.0), np.full(7, 0.9), 0.015)  # measured is ignored here
    second = stream.tick(0.02)
    assert second is not None
    assert np.all(np.abs(second - first) <= LIMITS * 0.01 * (1 + RELATIVE))
    assert np.all(second < first)  # toward the new goal, from the last command


def test_a_clock_that_goes_back_makes_no_step() -> None:
    stream = CommandStream(LIMITS, 1.0, 100.0)
    stream.set_goal(np.full(7, 1.0), np.zeros(7), 10.0)
    assert stream.tick(10.01) is not None
    assert stream.tick(3.0) is None  # sim time restarted
    q = stream.tick(3.01)
    assert q is not None and np.all(q <= 0.03 * LIMITS * (1 + RELATIVE))


def test_trajectory_time_is_decided_by_the_slowest_joint() -> None:
    start, goal = np.zeros(7), np.array([0.3, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    assert trajectory_time(start, goal, LIMITS) == pytest.approx(0.5)  # 1 rad at 2 rad/s
    assert trajectory_time(start, goal, LIMITS * 0.5) == pytest.approx(1.0)
    assert trajectory_time(goal, goal, LIMITS) == 0.0


def test_arrival_is_told_once_when_the_stream_is_done_and_the_arm_at_the_goal() -> None:
    watch = ArrivalWatch(np.radians(0.01))
    command, goal = np.array([0.1, 0.2, 0.3, 0.4]), np.full(7, 0.5)
    assert watch.arrived(goal, streaming=False) is None  # nothing commanded yet
    watch.watch(command, goal)
    assert watch.arrived(goal, streaming=True) is None  # a setpoint still to send
    assert watch.arrived(goal + np.radians(0.02), streaming=False) is None  # not there
    np.testing.assert_array_equal(watch.arrived(goal, streaming=False), command)  # at it
    assert watch.arrived(goal, streaming=False) is None  # told once
    # near the goal (a real arm's tracking error, or the last setpoint still on its way):
    # only after ARRIVAL_STATES states in a row within the tolerance
    near = goal + np.radians(0.005)
    watch.watch(command, goal)
    for _ in range(ARRIVAL_STATES - 1):
        assert watch.arrived(near, streaming=False) is None
    assert watch.arrived(goal + np.radians(0.02), streaming=False) is None  # out again
    for _ in range(ARRIVAL_STATES - 1):
        assert watch.arrived(near, streaming=False) is None
    np.testing.assert_array_equal(watch.arrived(near, streaming=False), command)
    watch.watch(command, goal)
    watch.watch(command + 1.0, goal + 0.1)  # a newer command replaces the older one
    assert watch.arrived(goal, streaming=False) is None
    np.testing.assert_array_equal(watch.arrived(goal + 0.1, streaming=False), command + 1.0)

"""The arm simulator's motion model: URDF joints, clamping, speed limiting, bad commands."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.config import armar3_joint_names
from reach_rl_ros.robot.joint_motion import JointMotion, parse_urdf_joints, positions_by_name

ROOT = Path(__file__).resolve().parents[1]
ARMAR3 = (ROOT / "urdf" / "armar3.urdf").read_text()
RIGHT = armar3_joint_names("right")
LEFT = armar3_joint_names("left")

SMALL = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <joint name="fixed" type="fixed"><parent link="a"/><child link="b"/></joint>
  <joint name="spin" type="continuous"><parent link="a"/><child link="c"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="d"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="1"/></joint>
  <joint name="copy" type="revolute"><parent link="a"/><child link="e"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="spin"/></joint>
  <joint name="free" type="floating"><parent link="a"/><child link="e"/></joint>
</robot>"""


def motion(max_speed: float = 0.0) -> JointMotion:
    return JointMotion(parse_urdf_joints(ARMAR3), RIGHT, max_speed=max_speed)


def test_armar3_has_14_revolute_joints_with_the_files_limits() -> None:
    joints = parse_urdf_joints(ARMAR3)
    assert [j.name for j in joints] == [*RIGHT, *LEFT]
    assert {j.type for j in joints} == {"revolute"}
    elbow = next(j for j in joints if j.name == "right_elbow_joint")
    assert (elbow.lower, elbow.upper) == (-1.99979825694, 0.959931088597)
    by_name = {j.name: j for j in joints}
    for right, left in zip(RIGHT, LEFT):  # the left arm mirrors the right one
        assert by_name[left].lower == -by_name[right].upper
        assert by_name[left].upper == -by_name[right].lower
    assert all(j.lower < 0.0 < j.upper for j in joints)


def test_joint_types_other_than_1_dof_or_mimic_are_left_out() -> None:
    joints = parse_urdf_joints(SMALL)
    assert [(j.name, j.type) for j in joints] == [("spin", "continuous"), ("slide", "prismatic")]
    assert joints[0].lower == -math.inf and joints[0].upper == math.inf
    assert (joints[1].lower, joints[1].upper) == (-0.1, 0.2)


@pytest.mark.parametrize(("text", "needle"), [
    ("<robot", "could not parse"),
    ("<sdf/>", "not a URDF"),
    ('<robot><joint name="j" type="revolute"/></robot>', "has no <limit>"),
    ('<robot><joint name="j" type="revolute"><limit lower="1" upper="0"/></joint></robot>',
     "not a range"),
    ('<robot><joint name="j" type="revolute"><limit lower="x"/></joint></robot>',
     "not numbers"),
    ('<robot><joint type="revolute"/></robot>', "no name"),
    ('<robot><joint name="j" type="continuous"/><joint name="j" type="continuous"/></robot>',
     "repeated: j"),
])
def test_malformed_urdf_is_a_clear_error(text: str, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        parse_urdf_joints(text)


def test_a_command_is_reached_at_once_without_a_speed_limit() -> None:
    m = motion()
    goal = [0.1, 0.2, -0.3, -0.4, 0.5, 0.1, -0.2]
    assert m.command(goal) == ()
    assert m.positions[:7].tolist() == goal
    assert m.positions[7:].tolist() == [0.0] * 7  # the left arm is not commanded
    assert m.at_goal and not m.advance(0.01)


def test_a_command_beyond_a_limit_is_clamped_and_reported() -> None:
    m = motion()
    clamps = m.command([0.0, 0.0, 0.0, 3.0, -5.0, 0.0, 0.0])
    assert [c.joint for c in clamps] == ["right_elbow_joint", "right_underarm_joint"]
    elbow, underarm = clamps
    assert elbow.limit == 0.959931088597 and elbow.excess == pytest.approx(3.0 - 0.959931088597)
    assert underarm.limit == -1.21562182401 and underarm.excess < 0
    assert m.positions[3] == 0.959931088597 and m.positions[4] == -1.21562182401
    text = elbow.describe()
    assert "right_elbow_joint" in text and "upper limit" in text and "clamped" in text
    assert f"{math.degrees(3.0 - 0.959931088597):.2f}°" in text
    assert "lower limit" in underarm.describe()


def test_commands_follow_the_configured_joint_order() -> None:
    order = ("right_elbow_joint", "left_elbow_joint")
    m = JointMotion(parse_urdf_joints(ARMAR3), order)
    m.command([-0.5, 0.5])
    assert m.positions[m.names.index("right_elbow_joint")] == -0.5
    assert m.positions[m.names.index("left_elbow_joint")] == 0.5


@pytest.mark.parametrize(("command", "needle"), [
    ([0.0] * 6, "expected 7 values"),
    ([0.0] * 8, "expected 7 values"),
    ([0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0], "right_shoulder_2_joint = nan"),
    ([0.0, 0.0, 0.0, math.inf, 0.0, 0.0, 0.0], "right_elbow_joint = inf"),
    (["a"] * 7, "must be numbers"),
])
def test_bad_commands_are_rejected_and_change_nothing(command: list, needle: str) -> None:
    m = motion()
    m.command([0.1] * 7)
    before = m.positions.copy()
    with pytest.raises(ValueError, match=needle):
        m.command(command)
    assert np.array_equal(m.positions, before) and np.array_equal(m.goal, before)


def test_the_speed_limit_moves_all_joints_on_a_line_arriving_together() -> None:
    m = motion(max_speed=1.0)
    goal = np.array([0.5, 0.25, -0.5, -0.1, 0.0, 0.2, 0.0])
    m.command(goal)
    assert not m.positions.any()  # nothing moves until time passes
    trace = []
    while m.advance(0.01):
        trace.append(m.positions[:7].copy())
        assert np.abs(m.velocities).max() <= 1.0 + 1e-12
    assert len(trace) == 50  # 0.5 rad at 1 rad/s in 10 ms steps
    assert np.array_equal(m.positions[:7], goal) and m.at_goal
    steps = np.diff(np.vstack([np.zeros(7), *trace]), axis=0)
    assert np.abs(steps).max() <= 0.01 + 1e-12
    for point in trace:  # on the straight line from the start to the goal
        s = point[0] / goal[0]
        assert np.allclose(point, s * goal, atol=1e-12)
    assert not m.velocities.any()


def test_the_speed_limit_can_change_while_moving() -> None:
    m = motion(max_speed=0.5)
    m.command([1.0, 0, 0, 0, 0, 0, 0])
    m.advance(0.1)
    assert m.positions[0] == pytest.approx(0.05)
    assert not m.advance(0.0)
    m.max_speed = 0.0
    assert m.advance(0.01) and m.positions[0] == 1.0
    with pytest.raises(ValueError, match="max_speed"):
        m.max_speed = -1.0
    with pytest.raises(ValueError, match="dt"):
        m.advance(-0.1)


def test_initial_positions_are_in_urdf_order_and_clamped() -> None:
    joints = parse_urdf_joints(ARMAR3)
    initial = [0.01 * i for i in range(14)]
    m = JointMotion(joints, RIGHT, initial)
    assert m.initial_clamps == ()
    assert m.positions.tolist() == pytest.approx(initial)
    m = JointMotion(joints, RIGHT, [0.0] * 3 + [2.0] + [0.0] * 10)
    assert [c.joint for c in m.initial_clamps] == ["right_elbow_joint"]
    assert m.positions[3] == 0.959931088597 and m.at_goal
    with pytest.raises(ValueError, match="expected 14 values"):
        JointMotion(joints, RIGHT, [0.0] * 7)
    with pytest.raises(ValueError, match="not in the URDF: nope"):
        JointMotion(joints, ("nope",))
    with pytest.raises(ValueError, match="distinct"):
        JointMotion(joints, (RIGHT[0], RIGHT[0]))


@given(st.lists(st.floats(-10.0, 10.0), min_size=7, max_size=7),
       st.floats(0.0, 5.0), st.lists(st.floats(0.0, 0.2), min_size=1, max_size=20))
def test_positions_stay_inside_the_limits_and_under_the_speed(
        command: list[float], speed: float, steps: list[float]) -> None:
    m = motion(max_speed=speed)
    m.command(command)
    for dt in steps:
        before = m.positions.copy()
        m.advance(dt)
        assert np.all(m.positions >= m.lower) and np.all(m.positions <= m.upper)
        if speed > 0:
            assert np.abs(m.positions - before).max() <= speed * dt + 1e-9


def test_positions_by_name_reads_any_order_and_names_the_problem() -> None:
    names = [*reversed(LEFT), *reversed(RIGHT)]
    values = [float(i) for i in range(14)]
    q = positions_by_name(names, values, RIGHT)
    assert q.tolist() == [13.0, 12.0, 11.0, 10.0, 9.0, 8.0, 7.0]
    nan_left = [*[math.nan] * 7, *values[7:]]
    assert positions_by_name(names, nan_left, RIGHT).tolist() == q.tolist()  # not ours
    with pytest.raises(ValueError, match="lacks right_elbow_joint"):
        positions_by_name([n for n in names if n != "right_elbow_joint"], values[:13], RIGHT)
    with pytest.raises(ValueError, match="14 names but 13 positions"):
        positions_by_name(names, values[:13], RIGHT)
    with pytest.raises(ValueError, match="right_wrist_2_joint = nan"):
        positions_by_name(names, [*values[:7], math.nan, *values[8:]], RIGHT)
    with pytest.raises(ValueError, match="repeats right_wrist_2_joint"):
        positions_by_name([*names, "right_wrist_2_joint"], [*values, 0.0], RIGHT)

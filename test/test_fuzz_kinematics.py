"""Fuzzing the kinematics node: whatever arrives on joint_states and arm_parameter_command, it
stays up, still works afterwards, and publishes nothing non-finite or beyond the URDF limits.

Most of it at the logic level (:mod:`reach_rl_ros.node_logic.kinematics`, where the node's
decisions live), with Hypothesis; one burst over DDS against the node process; and the time
bound of one unreachable command at the largest iteration budget the config allows.
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from recording_log import Log

from reach_rl_ros.config.components import IK_MAX_ITERATIONS, ArmKinematicsConfig
from reach_rl_ros.node_logic.kinematics import (
    JOINT_BOUND_RAD,
    PARAMETER_BOUND_RAD,
    ArmStates,
    KinematicsLogic,
)
from reach_rl_ros.node_logic.robust import FaultLog
from reach_rl_ros.robot.armar3_urdf import build_urdf
from reach_rl_ros.robot.kinematics import ArmKinematics

RIGHT = [f"right_{p}_joint" for p in ("shoulder_1", "shoulder_2", "upperarm", "elbow",
                                      "underarm", "wrist_1", "wrist_2")]
LEFT = [n.replace("right_", "left_") for n in RIGHT]
REFERENCE = np.radians([60.0, 75.0, 90.0, 30.0])
POSTURE = np.radians([10.0, 20.0, -10.0, -30.0, 0.0, 0.0, 0.0])
OTHER = np.radians([-20.0, 40.0, 15.0, -60.0, 0.0, 0.0, 0.0])
UNREACHABLE = np.radians([170.0, 0.0, 10.0, 0.0])
TENTH_DEGREE = math.radians(0.1)
NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 2.2e-308, 0.0, -0.0,
         PARAMETER_BOUND_RAD, math.nextafter(PARAMETER_BOUND_RAD, math.inf), 3.0, -3.0, 1e9]
URDF = build_urdf()
KIN = ArmKinematics(URDF)


def new_logic(kinematics: ArmKinematics = KIN) -> tuple[KinematicsLogic, Log]:
    log = Log()
    return KinematicsLogic(kinematics, REFERENCE, FaultLog(log)), log


def check_states(out: ArmStates) -> None:
    assert np.isfinite(out.parameters).all() and out.parameters.shape == (4,)
    assert np.isfinite(out.tcp_position).all()
    assert math.isclose(sum(v * v for v in out.quaternion), 1.0, abs_tol=1e-9)


def check_joints(joints: np.ndarray, kin: ArmKinematics = KIN) -> None:
    assert joints.shape == (7,) and np.isfinite(joints).all()
    assert np.all(joints >= kin.lower) and np.all(joints <= kin.upper)


def check_readable(log: Log) -> None:
    for line in log.lines:
        assert len(line) < 3000 and not re.search(r"\d{20}", line), line


values = st.one_of(st.sampled_from(NASTY), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-4.0, 4.0))
names = st.lists(st.sampled_from([*RIGHT, *LEFT, "unknown_joint", ""]), max_size=16)
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


@st.composite
def joint_states(draw: Any) -> tuple[str, list[str], list[float], tuple[int, int]]:
    """Mostly the 14 arm joints in some order (so the value checks are reached), sometimes
    random names; positions of the names' length, or not; nasty values somewhere."""
    if draw(st.booleans()):
        chosen = draw(st.permutations([*LEFT, *RIGHT]))
        if draw(st.booleans()):
            chosen = [*chosen, draw(st.sampled_from([*RIGHT, "unknown_joint"]))]  # dup/extra
    else:
        chosen = draw(names)
    base = [float(v) for v in draw(st.lists(st.floats(-1.0, 1.0), min_size=len(chosen),
                                            max_size=len(chosen)))]
    for i in draw(st.lists(st.integers(0, max(0, len(base) - 1)), max_size=3)):
        if base:
            base[i] = draw(values)
    delta = draw(st.one_of(st.just(0), st.sampled_from([-1, 1, -len(base)])))
    positions = base[:len(base) + delta] if delta < 0 else base + [0.0] * delta
    return "joint_states", chosen, positions, draw(stamps)


commands = st.tuples(st.just("command"), st.one_of(
    st.lists(values, min_size=4, max_size=4),
    st.lists(values, max_size=9),
    st.lists(st.floats(-PARAMETER_BOUND_RAD, PARAMETER_BOUND_RAD), min_size=4, max_size=4)))
messages = st.lists(st.one_of(joint_states(), commands), max_size=12)


def feed(logic: KinematicsLogic, message: tuple[Any, ...]) -> None:
    """One message into the logic; whatever comes out must be publishable."""
    if message[0] == "joint_states":
        _, msg_names, positions, stamp = message
        out = logic.on_joint_states(msg_names, positions, stamp)
        if out is not None:
            check_states(out)
            assert out.stamp == stamp
            assert logic.joints is not None
            check_joints(logic.joints)
    else:
        out = logic.on_command(message[1])
        if out is not None:
            assert (out.joints is None) != (out.refused is None)
            if out.joints is not None:
                check_joints(out.joints)
            else:
                assert np.isfinite(out.refused).all()
                assert np.all(np.abs(out.refused) <= PARAMETER_BOUND_RAD)


def still_works(logic: KinematicsLogic) -> None:
    """A valid joint state yields its arm states; a reachable command a joint command."""
    out = logic.on_joint_states([*LEFT, *RIGHT], [0.0] * 7 + POSTURE.tolist(), (7, 250))
    assert out is not None and out.stamp == (7, 250)
    check_states(out)
    expected = KIN.forward(POSTURE, reference=REFERENCE)
    assert np.allclose(out.parameters, expected.parameters, atol=1e-9)
    target = KIN.parameters(OTHER)
    result = logic.on_command(target.tolist())
    assert result is not None and result.joints is not None
    check_joints(result.joints)
    reached = KIN.parameters(result.joints)
    assert np.abs(reached - target).max() < TENTH_DEGREE


@given(messages)
def test_any_burst_of_messages_leaves_the_logic_working(burst: list[tuple[Any, ...]]) -> None:
    logic, log = new_logic()
    for message in burst:
        feed(logic, message)
    assert logic.faults.errors == 0
    still_works(logic)
    check_readable(log)


@given(st.lists(values, min_size=4, max_size=4), st.integers(0, 6), values)
def test_a_bad_value_in_an_arm_joint_never_reaches_the_kinematics(
        command: list[float], joint: int, value: float) -> None:
    logic, log = new_logic()
    positions = [0.0] * 7 + POSTURE.tolist()
    positions[7 + joint] = value
    out = logic.on_joint_states([*LEFT, *RIGHT], positions, (1, 0))
    if not math.isfinite(value) or abs(value) > JOINT_BOUND_RAD:
        assert out is None and logic.joints is None
        assert "dropped joint_states" in log.lines[-1] and RIGHT[joint] in log.lines[-1]
    else:
        assert out is not None
        check_states(out)
        q = np.array(POSTURE)
        q[joint] = value
        assert np.array_equal(logic.joints, np.clip(q, KIN.lower, KIN.upper))
    feed(logic, ("command", command))
    still_works(logic)
    check_readable(log)


def test_faults_name_topic_field_and_bound() -> None:
    logic, log = new_logic()
    assert logic.on_command(KIN.parameters(OTHER).tolist()) is None
    assert log.lines[-1] == "refused arm_parameter_command: no joint_states received yet"
    positions = [0.0] * 7 + POSTURE.tolist()
    positions[7 + 3] = 3.0  # the elbow's upper limit is 0.96 rad
    out = logic.on_joint_states([*LEFT, *RIGHT], positions, (3, 0))
    assert out is not None
    assert "joint_states: right_elbow_joint = 3 rad is beyond its upper limit 0.9599" in \
        log.lines[-1] and "clamped" in log.lines[-1]
    clamped = np.clip(np.array(positions[7:]), KIN.lower, KIN.upper)
    assert np.allclose(out.parameters, KIN.forward(clamped, REFERENCE).parameters, atol=1e-12)
    assert logic.on_command([0.1, math.nan, 0.3, 0.4]) is None
    assert "dropped arm_parameter_command: data[1] (upper_arm_yaw) = nan not finite" in \
        log.lines[-1]
    assert logic.on_command([1e308, 0.0, 0.0, 0.0]) is None
    assert "data[0] (upper_arm_elevation) = 1e+308 beyond ±12.57" in log.lines[-1]
    assert logic.on_command([0.1] * 3) is None
    assert "data has 3 values" in log.lines[-1]
    positions[7 + 3] = 1e308
    assert logic.on_joint_states([*LEFT, *RIGHT], positions, (4, 0)) is None
    assert "right_elbow_joint = 1e+308 is beyond ±12.57" in log.lines[-1]
    assert logic.on_joint_states(RIGHT, [0.0] * 7, (4, 1_000_000_000)) is None
    assert "header.stamp.nanosec = 1000000000" in log.lines[-1]
    assert logic.on_joint_states([*RIGHT, RIGHT[2]], [0.0] * 8, (4, 0)) is None
    assert "repeats right_upperarm_joint" in log.lines[-1]
    assert logic.on_joint_states(RIGHT[:6], [0.0] * 6, (4, 0)) is None
    assert "lacks right_wrist_2_joint" in log.lines[-1]
    assert logic.on_joint_states(["x"] * 2000, [0.0] * 2000, (4, 0)) is None
    assert "2000 names" in log.lines[-1]
    refused = logic.on_command(UNREACHABLE.tolist())
    assert refused is not None and refused.joints is None
    assert "not commanded: unreachable within the joint limits" in log.lines[-1]
    causes = set(logic.faults.counts)
    assert {"arm_parameter_command:no_joint_states", "joint_states.position:limits",
            "arm_parameter_command.data:finite", "arm_parameter_command.data:range",
            "arm_parameter_command.data:length", "joint_states.position:range",
            "joint_states.header.stamp:nanosec", "joint_states.name:repeated",
            "joint_states.name:missing", "joint_states.name:length",
            "arm_parameter_command:not_commanded"} == causes
    assert logic.faults.last_fault == log.lines[-1]
    check_readable(log)


def test_one_unreachable_command_at_the_largest_iteration_budget_is_bounded_in_time() -> None:
    """The issue: ik_max_iterations at 1e9 stalled the node for 30 s and more. The config now
    stops at IK_MAX_ITERATIONS; one unreachable command (the first also builds the seed
    tables) must stay well under a second."""
    kin = ArmKinematics(URDF, ArmKinematicsConfig(ik_max_iterations=IK_MAX_ITERATIONS))
    logic, _ = new_logic(kin)
    assert logic.on_joint_states(RIGHT, POSTURE.tolist(), (1, 0)) is not None
    rng = np.random.default_rng(0)
    targets = [UNREACHABLE, *rng.uniform(-PARAMETER_BOUND_RAD, PARAMETER_BOUND_RAD, (8, 4))]
    worst = 0.0
    for target in targets:
        start = time.perf_counter()
        out = logic.on_command(target.tolist())
        worst = max(worst, time.perf_counter() - start)
        assert out is not None
        if out.joints is not None:
            check_joints(out.joints, kin)
    print(f"worst unreachable command at {IK_MAX_ITERATIONS} iterations: {worst * 1e3:.1f} ms")
    assert worst < 1.0


# -- over DDS: one burst against the node process --------------------------------------------


@pytest.mark.ros
def test_a_burst_of_bad_messages_over_dds(graph: Any) -> None:
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    node = graph.start("kinematics")
    probe = graph.probe
    params = probe.subscribe(JointState, "arm_parameter_states")
    commands = probe.subscribe(Float64MultiArray, "forward_position_controller/commands")
    joints_pub = probe.publisher(JointState, "joint_states", 100)
    command_pub = probe.publisher(Float64MultiArray, "arm_parameter_command", 100)
    assert probe.wait_for_subscribers(joints_pub, 15.0), node.describe()
    assert probe.wait_for_subscribers(command_pub)

    def joint_state(right: list[float], sec: int = 7, nanosec: int = 0,
                    msg_names: list[str] | None = None) -> JointState:
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.name = [*LEFT, *RIGHT] if msg_names is None else msg_names
        msg.position = [0.0] * 7 + right if msg_names is None else right
        return msg

    good = POSTURE.tolist()
    bad_states = [joint_state([*good[:3], v, *good[4:]]) for v in NASTY] + [
        joint_state(good, msg_names=RIGHT[:6]),                        # missing joint
        joint_state([*good, 0.0], msg_names=[*RIGHT, RIGHT[0]]),       # duplicate joint
        joint_state(good, msg_names=[*RIGHT[:6], "unknown_joint"]),    # unknown joint
        joint_state(good[:5], msg_names=RIGHT),                        # wrong length
        joint_state([], msg_names=[]),                                 # empty
        joint_state(good, sec=-2**31),                                 # stale stamp
        joint_state(good, sec=2**31 - 1, nanosec=999_999_999),         # future stamp
        joint_state(good, nanosec=2**32 - 1),                          # malformed stamp
    ]
    bad_commands = [[v, 0.5, 1.5, 0.2] for v in NASTY] + [[], [0.1] * 3, [0.1] * 5,
                                                          UNREACHABLE.tolist()]
    for _ in range(3):  # a burst: 3 × ~45 messages as fast as the probe can send them
        for msg in bad_states:
            joints_pub.publish(msg)
        for data in bad_commands:
            command_pub.publish(Float64MultiArray(data=data))
    probe.spin_for(0.5)
    assert node.running, node.describe()

    count, sent = len(params), len(commands)
    joints_pub.publish(joint_state(good, sec=9, nanosec=5))
    assert probe.spin_until(lambda: len(params) > count and params.last.header.stamp.sec == 9,
                            5.0), node.describe()
    expected = KIN.forward(POSTURE, reference=REFERENCE).parameters
    assert np.allclose(params.last.position, expected, atol=1e-9)
    target = KIN.parameters(OTHER)
    command_pub.publish(Float64MultiArray(data=target.tolist()))
    assert probe.spin_until(lambda: len(commands) > sent, 5.0), node.describe()
    # the node sends the way there in steps: the last one (after a pause) is the IK result
    previous = -1
    while len(commands) != previous:
        previous = len(commands)
        probe.spin_for(0.3)
    q = np.array(commands.last.data)
    check_joints(q)
    assert np.abs(KIN.parameters(q) - target).max() < TENTH_DEGREE
    for msg in params.messages:
        assert np.isfinite(msg.position).all() and len(msg.position) == 4
    for msg in commands.messages:
        check_joints(np.array(msg.data))
    log = node.log()
    assert "dropped joint_states" in log and "dropped arm_parameter_command" in log
    assert "unexpected" not in log and "Traceback" not in log, node.describe()

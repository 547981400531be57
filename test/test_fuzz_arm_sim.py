"""Fuzzing arm_sim: whatever arrives on forward_position_controller/commands, and however time
passes, it stays up, still obeys a valid command, and publishes only finite joint states
inside the URDF limits.

At the logic level (:mod:`reach_rl_ros.node_logic.arm_sim`) with Hypothesis, and one burst
over DDS against the node process.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from recording_log import Log

from reach_rl_ros.config.components import armar3_joint_names
from reach_rl_ros.node_logic.arm_sim import COMMAND_BOUND, COMMAND_TOPIC, ArmSimLogic
from reach_rl_ros.node_logic.robust import FaultLog
from reach_rl_ros.robot.joint_motion import JointMotion, parse_urdf_joints

ROOT = Path(__file__).resolve().parents[1]
JOINTS = parse_urdf_joints((ROOT / "urdf" / "armar3.urdf").read_text())
RIGHT = list(armar3_joint_names("right"))
LOWER = np.array([j.lower for j in JOINTS])
UPPER = np.array([j.upper for j in JOINTS])
GOAL = [0.3, 0.2, -0.3, -0.5, 0.4, 0.1, -0.1]
NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 2.2e-308, 0.0, -0.0,
         COMMAND_BOUND, math.nextafter(COMMAND_BOUND, math.inf), 3.0, -3.0, 1e9]


def new_logic(max_speed: float = 0.0) -> tuple[ArmSimLogic, Log]:
    log = Log()
    return ArmSimLogic(JointMotion(JOINTS, RIGHT, None, max_speed), FaultLog(log), 0.0), log


def check_state(logic: ArmSimLogic) -> np.ndarray:
    state = logic.state()
    assert state is not None
    names, positions, velocities = state
    q = np.array(positions)
    assert list(names) == [j.name for j in JOINTS]
    assert np.isfinite(q).all() and np.isfinite(velocities).all()
    assert np.all(q >= LOWER) and np.all(q <= UPPER)
    return q


def right(q: np.ndarray) -> np.ndarray:
    index = [[j.name for j in JOINTS].index(n) for n in RIGHT]
    return q[index]


values = st.one_of(st.sampled_from(NASTY), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-4.0, 4.0))
commands = st.one_of(st.lists(values, min_size=7, max_size=7), st.lists(values, max_size=12),
                     st.lists(st.floats(-COMMAND_BOUND, COMMAND_BOUND), min_size=7,
                              max_size=7))
gaps = st.one_of(st.sampled_from([0.0, 1e-300, 5e-324, 1e-9, 0.01, 1e6, -1.0]),
                 st.floats(0.0, 10.0))
"""Time between two messages (s); -1: the clock going backwards (the logic must not)."""


@given(st.lists(st.tuples(commands, gaps), max_size=12),
       st.sampled_from([0.0, 0.0, 1e-9, 1.0, 100.0]))
def test_any_burst_of_commands_leaves_the_arm_working(
        burst: list[tuple[list[float], float]], max_speed: float) -> None:
    logic, log = new_logic(max_speed)
    now = latest = 0.0
    for data, gap in burst:
        now += gap
        logic.on_command(data, now)
        check_state(logic)
        logic.step(now + gap / 2)  # a timer tick between commands
        check_state(logic)
        latest = max(latest, now, now + gap / 2)
    assert logic.faults.errors == 0
    assert logic.on_command(GOAL, latest)
    logic.step(latest + (10.0 / max_speed if max_speed else 0.0))  # 10 rad at top speed
    assert np.allclose(right(check_state(logic)), GOAL, atol=1e-12)
    for line in log.lines:
        assert len(line) < 3000 and not re.search(r"\d{20}", line), line


@given(st.lists(values, min_size=7, max_size=7))
def test_a_command_is_taken_clamped_or_dropped_by_its_values(data: list[float]) -> None:
    logic, log = new_logic()
    before = check_state(logic)
    taken = logic.on_command(data, 1.0)
    q = check_state(logic)
    finite = all(math.isfinite(v) and abs(v) <= COMMAND_BOUND for v in data)
    assert taken == finite
    if finite:
        expected = np.clip(data, right(LOWER), right(UPPER))
        assert np.array_equal(right(q), expected)
        beyond = not np.array_equal(expected, data)
        assert beyond == bool(log.lines and "beyond the joint limits" in log.lines[-1])
    else:
        assert np.array_equal(q, before)
        assert log.lines[-1].startswith(f"dropped command on {COMMAND_TOPIC}: data[")


def test_faults_name_topic_field_and_bound() -> None:
    logic, log = new_logic()
    assert not logic.on_command([0.1] * 6, 0.0)
    assert log.lines[-1].startswith(f"dropped command on {COMMAND_TOPIC}: data has 6 values "
                                    "(expected 7 values (right_shoulder_1_joint")
    assert not logic.on_command([0.1, math.nan, *[0.1] * 5], 0.0)
    assert "data[1] (right_shoulder_2_joint) = nan not finite" in log.lines[-1]
    assert not logic.on_command([1e308, *[0.1] * 6], 0.0)
    assert "data[0] (right_shoulder_1_joint) = 1e+308 beyond ±12.57" in log.lines[-1]
    assert logic.on_command([0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0], 0.0)
    assert "right_elbow_joint: 3.0000 rad is 2.0401 rad" in log.lines[-1]
    assert set(logic.faults.counts) == {f"{COMMAND_TOPIC}.data:{k}" for k in
                                        ("length", "finite", "range", "limits")}
    assert logic.faults.dropped == 4 and logic.faults.last_fault == log.lines[-1]


# -- over DDS: one burst against the node process --------------------------------------------


@pytest.mark.ros
def test_a_burst_of_bad_commands_over_dds(graph: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    sim = graph.start("arm_sim")
    probe = graph.probe
    states = probe.subscribe(JointState, "joint_states", 100)
    diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics", 100)
    commands = probe.publisher(Float64MultiArray, COMMAND_TOPIC, 100)
    assert probe.wait_for_subscribers(commands, 15.0), sim.describe()
    assert probe.spin_until(lambda: len(states) > 0, 10.0), sim.describe()
    bad = [[v, *GOAL[1:]] for v in NASTY] + [[], [0.1] * 6, [0.1] * 8, [math.nan] * 7,
                                              [1e308] * 100]
    for _ in range(5):  # a burst: 5 × 20 messages as fast as the probe can send them
        for data in bad:
            commands.publish(Float64MultiArray(data=data))
    probe.spin_for(0.5)
    assert sim.running, sim.describe()
    commands.publish(Float64MultiArray(data=GOAL))
    names = [j.name for j in JOINTS]

    def positions(msg: Any) -> np.ndarray:
        index = {n: i for i, n in enumerate(msg.name)}
        return np.array([msg.position[index[n]] for n in names])

    assert probe.spin_until(lambda: np.allclose(right(positions(states.last)), GOAL, atol=0.0),
                            5.0), sim.describe()
    for msg in states.messages:
        q = positions(msg)
        assert np.isfinite(q).all() and np.isfinite(msg.velocity).all()
        assert np.all(q >= LOWER) and np.all(q <= UPPER)
    log = sim.log()
    assert "dropped command" in log and "beyond the joint limits" in log
    assert "unexpected" not in log and "Traceback" not in log, sim.describe()

    def reported() -> dict[str, str] | None:
        """The node's status on /diagnostics once it reports the burst (WARN, drops counted;
        the subscription's queue of 10 loses most of a burst before the node sees it)."""
        for array in reversed(diagnostics.messages):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if ("arm_sim" in status.name and status.level == DiagnosticStatus.WARN
                        and int(values["dropped"]) > 0):
                    return values
        return None

    assert probe.spin_until(lambda: reported() is not None, 5.0), \
        [[(s.name, s.level, s.values) for s in a.status] for a in diagnostics.messages[-3:]]
    values = reported()
    assert values["errors"] == "0" and values["last_fault"], values

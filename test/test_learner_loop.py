"""reach_rl_ros.node_logic.learner_loop: the learner node's logic, driven without ROS."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach_rl_ros.config import Armar3Config, ConfigError, KernelConfig, PathLimitConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerFieldConfig, LearnerNodeConfig
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.posture_memory import PostureGoal, PostureMemory
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.node_logic.coach import CoachLoop
from reach_rl_ros.node_logic.inputs import InputError
from reach_rl_ros.node_logic.kinematics import NodeArm
from reach_rl_ros.node_logic.learner_loop import LearnerLoop, drive_in_process

SMALL = LearnerNodeConfig(seed=3, kernels=KernelConfig(count=2000),
                          path_limit=PathLimitConfig(initial=300))
TARGET = np.array(Armar3Config().target)
LEARNS = LearnerNodeConfig(seed=3, kernels=KernelConfig(count=2000))
"""Reaches the target from its second trial on (so successful learning is kept)."""


@pytest.fixture(scope="module")
def env() -> Armar3Arm:
    return Armar3Arm(Armar3Config())


def at_rest(loop: LearnerLoop, radians: np.ndarray, hand: np.ndarray, now: float,
            stamp: tuple[int, int] | None = None) -> None:
    """An arm done moving, as the kinematics node reports it: a state; if it is at the awaited
    command, that command's arrival echo; and the next state."""
    loop.on_measurement(radians, hand, now, stamp)
    awaited = loop.awaited
    if awaited is not None and np.max(np.abs(radians - awaited)) <= 1e-5:
        loop.on_reached(awaited, now)
    loop.on_measurement(radians, hand, now, stamp)


class Recorder:
    def __init__(self, config: LearnerNodeConfig = SMALL) -> None:
        self.commands: list[np.ndarray] = []
        self.trials: list[TrialResult] = []
        self.logs: list[tuple[str, str]] = []
        self.loop = LearnerLoop(config, self.commands.append, self.trials.append,
                                lambda level, text: self.logs.append((level, text)))


def test_the_loop_over_an_ideal_arm_equals_the_agent_in_process(env: Armar3Arm) -> None:
    """Through radians, measurements and refusals the loop learns exactly as the agent driven
    directly against the environment (and so as the batch experiments)."""
    _, results = drive_in_process(SMALL, env, TARGET, 6)
    cfg = SMALL
    agent = ReachingAgent(cfg.seed, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                          cfg.path_limit)
    reference = run_trials(agent, Armar3Arm(Armar3Config()), 6)
    assert [(r.steps, r.reached, r.retries) for r in results] == [
        (r.steps, r.reached, r.retries) for r in reference]
    assert sum(r.retries for r in results) > 0  # the joint limits came into play


def test_the_kinematics_nodes_logic_as_the_in_process_arm(env: Armar3Arm) -> None:
    """NodeArm measures what the kinematics node publishes for its joints (arm_sim's all-zero
    start, clamped), takes a command its IK reaches (the measurement is then that posture,
    to the IK's tolerance) and refuses one beyond the joint limits (the joints stay, the
    refusal is counted); drive_in_process learns on it as on the environment's arm."""
    arm = NodeArm()
    kinematics = arm.logic.kinematics
    _, first_hand = arm.measure()
    zero = np.clip(np.zeros(len(kinematics.joint_names)), kinematics.lower, kinematics.upper)
    np.testing.assert_allclose(first_hand, kinematics.forward(zero).tcp_position)
    start = np.radians(np.asarray(SMALL.start_deg, dtype=float))
    assert arm.command(start)
    radians, hand = arm.measure()
    np.testing.assert_allclose(radians, start, atol=1e-6)
    units = env.config.to_units(np.asarray(SMALL.start_deg, dtype=float))
    np.testing.assert_allclose(hand, env.hand(units[None])[0], atol=1e-6)
    joints = arm.joints.copy()
    assert not arm.command(np.radians([170.0, 80.0, 170.0, 170.0]))  # beyond the limits
    np.testing.assert_array_equal(arm.joints, joints)
    assert arm.faults.counts["arm_parameter_command:not_commanded"] == 1
    _, results = drive_in_process(SMALL, NodeArm(), TARGET, 6)
    assert sum(r.retries for r in results) > 0 and any(r.reached for r in results)


def test_a_trial_starts_at_the_start_posture() -> None:
    rec = Recorder()
    loop = rec.loop
    start = np.radians(SMALL.start_deg)
    at_rest(loop, np.zeros(4), np.zeros(3), 0.0)
    assert not rec.commands  # no target yet
    loop.set_target(TARGET, 0.0)
    np.testing.assert_array_equal(rec.commands[-1], start)
    at_rest(loop, np.zeros(4), np.zeros(3), 0.1)  # not there yet
    assert len(rec.commands) == 1 and not loop.agent.in_trial
    loop.on_tick(SMALL.step_timeout_s + 0.2)  # a late tick: the states have the say
    assert len(rec.commands) == 1
    at_rest(loop, np.zeros(4), np.zeros(3), SMALL.step_timeout_s + 0.2)
    loop.on_tick(SMALL.step_timeout_s + 0.2)  # still away for step_timeout_s: again
    assert len(rec.commands) == 2
    at_rest(loop, start, np.zeros(3), 2.5)
    assert loop.agent.in_trial and len(rec.commands) == 3  # the first step


def test_the_start_is_commanded_again_only_when_it_looks_lost() -> None:
    """A late callback (the node's clock far on, states that show the arm just started on
    its way) re-commands nothing; a start command with no state after it, by the node's
    clock; an arm on its way, however slowly, never."""
    rec = Recorder()
    loop = rec.loop
    start = np.radians(SMALL.start_deg)
    far = start + np.radians([20.0, -20.0, 10.0, 5.0])
    hand = np.zeros(3)
    loop.on_measurement(far, hand, 0.0, _stamp(0.0))
    loop.set_target(TARGET, 0.0)
    assert len(rec.commands) == 1
    loop.on_measurement(far, hand, 0.3, _stamp(0.3))
    loop.on_tick(0.3 + 3 * SMALL.step_timeout_s)  # the tick of a stalled node
    assert len(rec.commands) == 1, rec.logs
    for i in range(1, 40):  # slowly, 0.1 s of the arm's time a state
        t = 0.3 + 0.1 * i
        loop.on_measurement(far + (start - far) * i / 40, hand, t, _stamp(t))
        loop.on_tick(t)
    assert len(rec.commands) == 1, rec.logs
    silent = Recorder()
    silent.loop.set_target(TARGET, 0.0)  # no state at all
    silent.loop.on_tick(SMALL.step_timeout_s / 2)
    assert len(silent.commands) == 1
    silent.loop.on_tick(SMALL.step_timeout_s + 0.01)
    assert len(silent.commands) == 2
    assert any("commanding it again" in text for _, text in silent.logs)


def _in_trial(rec: Recorder) -> np.ndarray:
    start = np.radians(SMALL.start_deg)
    rec.loop.set_target(TARGET, 0.0)
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), 0.0)
    assert rec.loop.agent.in_trial
    return start


def _in_trial_without_echoes(rec: Recorder) -> tuple[np.ndarray, float]:
    """A trial begun at the start posture by stillness alone (a kinematics node that sends
    no arrival echoes); returns the start and the time the trial began."""
    start = np.radians(SMALL.start_deg)
    rec.loop.set_target(TARGET, 0.0)
    began = SMALL.settle_time_s
    for t in (0.0, began):
        rec.loop.on_measurement(start, np.array([0.5, -0.3, 1.1]), t, _stamp(t))
    assert rec.loop.agent.in_trial
    return start, began


def test_an_unmoved_arm_means_a_retry_and_a_refusal_retries_at_once() -> None:
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), 0.01)  # stale: keep waiting
    assert rec.commands[-1] is first
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), SMALL.settle_time_s + 0.02)
    assert rec.commands[-1] is first  # still, but it never moved: it may not have started
    rec.loop.on_tick(SMALL.step_timeout_s + 0.01)  # the node's clock alone decides nothing
    assert rec.commands[-1] is first
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), SMALL.step_timeout_s + 0.02)
    # no motion for step_timeout_s of the arm's states: it cannot go there
    retry = rec.commands[-1]
    assert retry is not first and not np.array_equal(retry, first)
    rec.loop.on_refused(first, 2.1)  # an old refusal: ignored
    assert rec.commands[-1] is retry
    rec.loop.on_refused(retry, 2.1)  # the refusal of the command we wait for: retry now
    assert rec.commands[-1] is not retry
    assert not rec.trials


def _stamp(seconds: float) -> tuple[int, int]:
    return int(seconds), round((seconds % 1) * 1e9)


def test_an_arm_that_stopped_short_settles_by_its_own_stamps() -> None:
    """Stillness counts in the states' stamps and only once the arm has moved: a pipeline
    that stalls (no states for a while, however long by the node's clock) ends no step."""
    rec = Recorder()
    start, t0 = _in_trial_without_echoes(rec)
    first = rec.commands[-1]
    hand = np.array([0.5, -0.3, 1.1])
    short = start + 0.5 * (first - start)  # on the way, then stuck there
    rec.loop.on_measurement(short, hand, t0 + 0.05, _stamp(t0 + 0.05))
    rec.loop.on_tick(t0 + SMALL.step_timeout_s - 0.01)  # no state since: a stalled pipeline
    assert rec.commands[-1] is first and rec.loop.agent.steps == 0
    late = t0 + SMALL.step_timeout_s - 0.005  # a burst of late states, stamped close together
    rec.loop.on_measurement(short, hand, late, _stamp(t0 + 0.06))
    rec.loop.on_measurement(short, hand, late, _stamp(t0 + 0.05 + SMALL.settle_time_s - 0.01))
    assert rec.commands[-1] is first and rec.loop.agent.steps == 0
    rec.loop.on_measurement(short, hand, late, _stamp(t0 + 0.05 + SMALL.settle_time_s))
    assert rec.loop.agent.steps == 1  # still for settle_time_s of the arm's time: observed
    assert rec.commands[-1] is not first


def test_a_command_counts_as_reached_once_the_arm_has_arrived_there() -> None:
    """Within reach_tolerance_deg but still moving: the step is the whole movement, so the
    learner waits for the kinematics node's arrival echo (or, without one, for the arm to
    stand still for step_timeout_s, since echoes have come)."""
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    hand = np.array([0.5, -0.3, 1.1])
    close = np.radians(SMALL.reach_tolerance_deg) * 0.5 * np.sign(start - first)
    rec.loop.on_measurement(first + close, hand, 0.01, _stamp(0.01))
    assert rec.loop.agent.steps == 0  # inside the tolerance, on the way
    rec.loop.on_measurement(first + close / 2, hand, 0.02, _stamp(0.02))
    rec.loop.on_measurement(first + close / 2, hand, 0.03, _stamp(0.03))
    assert rec.loop.agent.steps == 0  # a pause at a setpoint of the stream is no arrival
    rec.loop.on_reached(rec.commands[0], 0.03)  # an echo of another command: ignored
    rec.loop.on_reached(first, 0.03)  # the kinematics node: the arm is at the goal
    assert rec.loop.agent.steps == 0  # the state that shows it is still to come
    rec.loop.on_measurement(first, hand, 0.04, _stamp(0.04))
    assert rec.loop.agent.steps == 1
    second = rec.commands[-1]
    rec.loop.on_measurement(second + close, hand, 0.05, _stamp(0.05))  # no echo comes
    rec.loop.on_measurement(second + close, hand, 0.06, _stamp(0.05 + SMALL.settle_time_s))
    assert rec.loop.agent.steps == 1  # echoes have come: a pause is no arrival yet
    rec.loop.on_measurement(second + close, hand, 0.07,
                            _stamp(0.05 + SMALL.step_timeout_s + 0.001))
    assert rec.loop.agent.steps == 2  # still for step_timeout_s within the tolerance


def test_a_state_from_before_the_one_the_echo_names_ends_no_step() -> None:
    """The echo names the state that showed the arm at its goal; a state stamped before it,
    still on its way over another topic, is not the step's end."""
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    hand = np.array([0.5, -0.3, 1.1])
    rec.loop.on_reached(first, 0.05, _stamp(0.05))  # overtook the states it speaks of
    rec.loop.on_measurement(start + 0.9 * (first - start), hand, 0.05, _stamp(0.04))
    assert rec.loop.agent.steps == 0
    rec.loop.on_measurement(first, hand, 0.05, _stamp(0.05))
    assert rec.loop.agent.steps == 1


def test_once_arrivals_are_echoed_a_pause_short_of_the_goal_is_no_stop() -> None:
    """After a first arrival echo, standing still for settle_time_s short of the goal is a
    pause of the stream (a busy kinematics node), not a stall: only step_timeout_s counts."""
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    hand = np.array([0.5, -0.3, 1.1])
    rec.loop.on_reached(first, 0.01, _stamp(0.01))
    rec.loop.on_measurement(first, hand, 0.01, _stamp(0.01))
    assert rec.loop.agent.steps == 1
    second = rec.commands[-1]
    paused = first + 0.5 * (second - first)
    for t in (0.02, 0.03, 0.03 + SMALL.settle_time_s):
        rec.loop.on_measurement(paused, hand, t, _stamp(t))
    assert rec.loop.agent.steps == 1 and rec.commands[-1] is second
    late = 0.03 + SMALL.step_timeout_s
    rec.loop.on_measurement(paused, hand, late, _stamp(late))
    assert rec.loop.agent.steps == 2  # stopped short after all: observed where it is
    del start


def test_a_slow_arm_in_motion_does_not_time_out() -> None:
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    hand = np.array([0.5, -0.3, 1.1])
    now = 0.0
    for fraction in np.linspace(0.05, 0.5, 10):  # 10 step timeouts of slow, steady motion
        now += SMALL.step_timeout_s * 0.99
        rec.loop.on_measurement(start + fraction * (first - start), hand, now, _stamp(now))
        rec.loop.on_tick(now)
    assert rec.commands[-1] is first and rec.loop.agent.steps == 0
    rec.loop.on_tick(now + SMALL.step_timeout_s)  # no state: a stalled pipeline, wait
    assert rec.loop.agent.steps == 0
    stuck = start + 0.5 * (first - start)
    rec.loop.on_measurement(stuck, hand, now + SMALL.step_timeout_s, _stamp(now + 0.01))
    assert rec.loop.agent.steps == 0
    rec.loop.on_measurement(stuck, hand, now + SMALL.step_timeout_s,
                            _stamp(now + 0.01 + SMALL.step_timeout_s))
    assert rec.loop.agent.steps == 1  # its states unchanged for step_timeout_s


def test_a_reached_command_is_observed_and_the_next_one_sent() -> None:
    rec = Recorder()
    _in_trial(rec)
    first = rec.commands[-1]
    steps_before = rec.loop.agent.steps
    at_rest(rec.loop, first + 1e-6, np.array([0.52, -0.3, 1.12]), 0.01)
    assert rec.loop.agent.steps == steps_before + 1
    assert len(rec.commands) == 3 and not np.array_equal(rec.commands[-1], first)


def test_touching_ends_the_trial_and_max_trials_stops() -> None:
    rec = Recorder(dataclasses.replace(SMALL, max_trials=1))
    _in_trial(rec)
    at_rest(rec.loop, rec.commands[-1], TARGET + 0.01, 0.01)  # the hand in the sphere
    assert len(rec.trials) == 1 and rec.trials[0].reached and rec.trials[0].steps == 1
    assert not rec.loop.active
    count = len(rec.commands)
    rec.loop.on_tick(5.0)
    assert len(rec.commands) == count  # nothing more: max_trials reached
    assert any("max_trials" in text for _, text in rec.logs)


def test_idle_stops_and_a_new_target_keeps_the_old_weights() -> None:
    rec = Recorder()
    _in_trial(rec)
    rec.loop.set_config(dataclasses.replace(SMALL, mode="idle"), 0.1)
    assert not rec.loop.agent.in_trial
    count = len(rec.commands)
    rec.loop.on_tick(9.0)
    assert len(rec.commands) == count
    rec.loop.set_config(dataclasses.replace(SMALL, mode="learn"), 9.1)
    assert len(rec.commands) == count + 1  # back to the start posture
    first_key = rec.loop.agent.target
    rec.loop.set_target(TARGET + 0.001, 9.2)  # the same target within the resolution
    assert rec.loop.agent.target == first_key
    rec.loop.set_target(TARGET + 0.1, 9.3)
    assert rec.loop.agent.target != first_key
    assert rec.loop.agent.targets == sorted([first_key, rec.loop.agent.target])


def test_run_time_changes_reach_the_agent() -> None:
    rec = Recorder()
    changed = dataclasses.replace(SMALL, learning=dataclasses.replace(
        SMALL.learning, learning_rate=0.3), action=dataclasses.replace(
        SMALL.action, noise_fraction=0.0))
    rec.loop.set_config(changed, 0.0)
    assert rec.loop.agent.learning.learning_rate == 0.3
    assert rec.loop.agent.action.noise_fraction == 0.0


def test_bad_inputs_are_errors() -> None:
    loop = Recorder().loop
    with pytest.raises(ValueError, match="target"):
        loop.set_target(np.array([0.3, np.nan, 1.0]), 0.0)
    with pytest.raises(ValueError, match="measurement"):
        at_rest(loop, np.array([0.1, 0.2, 0.3]), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="measurement"):
        at_rest(loop, np.zeros(4), np.array([np.inf, 0, 0]), 0.0)


def test_exploit_mode_steps_without_learning() -> None:
    def approach(rec: Recorder) -> None:
        for i in range(5):  # the hand comes closer every step (reward D > 0), never touching
            hand = TARGET + np.array([0.3 - 0.02 * i, 0.0, 0.0])
            at_rest(rec.loop, rec.commands[-1], hand, 0.01 * (i + 1))

    exploit = Recorder(dataclasses.replace(SMALL, mode="exploit"))
    _in_trial(exploit)
    approach(exploit)
    assert exploit.loop.agent.steps == 5
    assert not exploit.loop.agent.weights().any()
    learn = Recorder()
    _in_trial(learn)
    approach(learn)
    assert learn.loop.agent.weights().any()  # the same steps in learn mode do learn


# -- coached mode ------------------------------------------------------------------------------

def _coached(trials: int = 3, **coaching: object) -> LearnerNodeConfig:
    return dataclasses.replace(SMALL, mode="coached", coaching=dataclasses.replace(
        SMALL.coaching, trials=trials, **coaching))


def _coach() -> CoachLoop:
    coach = CoachLoop(CoachNodeConfig())
    coach.set_target(TARGET)
    return coach


def test_coached_trials_follow_the_coach_then_the_learner_is_released(env: Armar3Arm) -> None:
    loop, results = drive_in_process(_coached(3), env, TARGET, 5, coach=_coach())
    assert [r.phase for r in results] == ["coached"] * 3 + ["learn"] * 2
    assert all(r.reached and r.steps <= 25 for r in results[:3])  # the coach leads there
    assert loop.config.mode == "learn" and loop.coached_for_target == 3
    assert loop.coach_missing == 0
    again, same = drive_in_process(_coached(3), env, TARGET, 5, coach=_coach())
    assert [(r.steps, r.reached) for r in same] == [(r.steps, r.reached) for r in results]
    np.testing.assert_array_equal(again.agent.weights(), loop.agent.weights())  # seeded


def test_the_release_is_announced_and_flips_negative_weights() -> None:
    from reach_rl_ros.core.learning import flip_negative

    modes: list[str] = []
    at_release: list[np.ndarray] = []
    commands: list[np.ndarray] = []
    loop = LearnerLoop(_coached(1), commands.append,
                       lambda result: at_release.append(loop.agent.weights()),
                       mode_changed=modes.append)
    coach = _coach()
    start = np.radians(SMALL.start_deg)
    loop.set_target(TARGET, 0.0)
    at_rest(loop, start, np.array([0.5, -0.3, 1.1]), 0.0)
    assert not loop.agent.in_trial and len(commands) == 1  # waiting for the coach
    loop.on_coach_command(coach.step_radians(start), 0.001)
    assert loop.agent.coached and len(commands) == 2
    at_rest(loop, commands[-1], np.array([0.52, -0.3, 1.12]), 0.01)
    assert len(commands) == 2  # the next step waits for the coach's answer to this state
    loop.on_coach_command(coach.step_radians(commands[-1]), 0.011)
    at_rest(loop, commands[-1], TARGET, 0.02)  # touched: the coached trial ends
    assert len(at_release) == 1 and (at_release[0] < 0).any()  # learned from punishment
    assert modes == ["learn"] and loop.config.mode == "learn"
    np.testing.assert_array_equal(loop.agent.weights(), flip_negative(at_release[0]))


def test_an_old_coach_command_is_not_used_for_a_new_state() -> None:
    commands: list[np.ndarray] = []
    loop = LearnerLoop(_coached(5), commands.append, lambda result: None)
    coach = _coach()
    start = np.radians(SMALL.start_deg)
    loop.set_target(TARGET, 0.0)
    loop.on_coach_command(coach.step_radians(start), 0.0)
    at_rest(loop, start, np.array([0.5, -0.3, 1.1]), 0.001)  # arrived after the command
    assert not loop.agent.in_trial
    loop.on_coach_command(coach.step_radians(start), 0.002)
    assert loop.agent.coached


def test_stamps_tell_which_state_a_coach_command_answers() -> None:
    """An answer for the previous state that arrives late is not taken for the new one; an
    answer that overtook its own state's measurement is."""
    commands: list[np.ndarray] = []
    loop = LearnerLoop(_coached(5), commands.append, lambda result: None)
    coach = _coach()
    start = np.radians(SMALL.start_deg)
    loop.set_target(TARGET, 0.0)
    at_rest(loop, start + 0.1, np.array([0.5, -0.3, 1.1]), 0.0, stamp=(1, 0))
    at_rest(loop, start, np.array([0.5, -0.3, 1.1]), 0.01, stamp=(2, 0))  # at the start
    assert not loop.agent.in_trial
    loop.on_coach_command(coach.step_radians(start + 0.1), 0.02, stamp=(1, 0))  # late, old
    assert not loop.agent.in_trial
    loop.on_coach_command(coach.step_radians(start), 0.03, stamp=(2, 0))
    assert loop.agent.coached
    step = len(commands)
    loop.on_coach_command(coach.step_radians(commands[-1]), 0.04, stamp=(3, 0))  # overtook
    at_rest(loop, commands[-1], np.array([0.52, -0.3, 1.12]), 0.05, stamp=(3, 0))
    assert len(commands) == step + 1  # the next step went out at once


def test_a_missing_coach_is_reported_and_the_learner_learns_alone(env: Armar3Arm) -> None:
    logs: list[tuple[str, str]] = []
    loop, results = drive_in_process(_coached(3), env, TARGET, 2)  # no coach at all
    assert [r.phase for r in results] == ["learn", "learn"]
    assert loop.coach_missing == 2 and loop.config.mode == "coached"
    rec = Recorder(_coached(3))
    rec.loop._log = lambda level, text: logs.append((level, text))
    start = np.radians(SMALL.start_deg)
    rec.loop.set_target(TARGET, 0.0)
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), 0.0)
    rec.loop.on_tick(0.2)
    assert not rec.loop.agent.in_trial  # still waiting
    rec.loop.on_tick(0.6)
    assert rec.loop.agent.in_trial and not rec.loop.agent.coached  # alone, ordinary rule
    assert any(level == "warn" and "no coach_command" in text for level, text in logs)


def _one_coached_step() -> Recorder:
    """A coached trial that has taken one step and waits for the coach's next answer."""
    rec = Recorder(_coached(3))
    coach = _coach()
    start = np.radians(SMALL.start_deg)
    rec.loop.set_target(TARGET, 0.0)
    at_rest(rec.loop, start, np.array([0.5, -0.3, 1.1]), 0.0)
    rec.loop.on_coach_command(coach.step_radians(start), 0.001)
    at_rest(rec.loop, rec.commands[-1], np.array([0.52, -0.3, 1.12]), 0.01)
    assert rec.loop.agent.coached
    return rec


def test_a_coach_falling_silent_ends_the_coached_trial_and_keeps_its_learning() -> None:
    rec = _one_coached_step()
    learned = rec.loop.agent.weights()
    assert learned.any()
    rec.loop.on_tick(0.6)  # no answer to the new state
    assert [(r.phase, r.reached, r.steps) for r in rec.trials] == [("coached", False, 1)]
    np.testing.assert_array_equal(rec.loop.agent.weights(), learned)  # kept, not undone
    assert rec.loop.coached_for_target == 1 and rec.loop.coach_missing == 1


def test_changing_the_mode_leaves_coaching_with_the_flip() -> None:
    from reach_rl_ros.core.learning import flip_negative

    rec = _one_coached_step()
    learned = rec.loop.agent.weights()
    rec.loop.set_config(dataclasses.replace(SMALL, mode="learn"), 0.02)
    np.testing.assert_array_equal(rec.loop.agent.weights(), flip_negative(learned))
    assert rec.trials == [] and not rec.loop.agent.in_trial  # abandoned, learning kept


def test_coaching_speeds_up_learning_alone_in_process(env: Armar3Arm) -> None:
    """Five coached trials with the natural-posture coach, then alone, against learning alone
    from the start (same seeds, default config): the coached learners converge (3 reached
    in a row) sooner. Measured for seeds 0-7: coached 1,1,3,1,1,1,1,1; alone 7,4,2,1,4,1,4,7."""
    from reach_rl_ros.coaching.protocol import convergence_trial

    base = LearnerNodeConfig(autosave=False, load_on_start=False)
    alone, coached = [], []
    for seed in (0, 1, 2, 3):
        cfg = dataclasses.replace(base, seed=seed)
        _, a = drive_in_process(cfg, env, TARGET, 6)
        five = dataclasses.replace(cfg.coaching, trials=5)
        _, c = drive_in_process(dataclasses.replace(cfg, mode="coached", coaching=five), env,
                                TARGET, 11, coach=_coach())
        alone.append(convergence_trial([r.reached for r in a]))
        coached.append(convergence_trial([r.reached for r in c[5:]]))
    assert max(coached) <= 3 and sum(coached) < sum(alone), (coached, alone)


# -- lifecycle: hold and release ---------------------------------------------------------------
def test_hold_stops_commanding_and_undoes_the_running_trial(env: Armar3Arm) -> None:
    """Deactivating the node holds the loop: no command while held, the running trial is
    abandoned with its learning undone, and release starts a trial from the start posture."""
    loop, _ = drive_in_process(SMALL, env, TARGET, 2)
    weights = loop.agent.weights().copy()
    sent: list[np.ndarray] = []
    loop._send_command = sent.append
    to_units = env.config.to_units

    def measure(radians: np.ndarray, now: float) -> None:
        at_rest(loop, radians, env.hand(to_units(np.degrees(radians))[None])[0], now)

    measure(np.radians(SMALL.start_deg), 100.0)  # at the start (commanded last): a trial
    assert loop.agent.in_trial and len(sent) == 1
    for i in range(3):  # steps learned from
        measure(sent[-1], 100.1 + 0.01 * i)
    assert loop.agent.in_trial and len(sent) == 4
    assert not np.array_equal(loop.agent.weights(), weights)
    loop.hold(101.0)
    assert not loop.active and not loop.agent.in_trial and len(sent) == 4
    np.testing.assert_array_equal(loop.agent.weights(), weights)  # its learning undone
    sent.clear()
    for t in range(5):
        measure(np.radians(SMALL.start_deg), 102.0 + t)
        loop.on_tick(102.5 + t * 10)
    loop.set_target(TARGET + 0.2, 120.0)  # a new target while held: still no command
    loop.reset(121.0)
    assert not sent
    loop.release(122.0)
    assert len(sent) == 1
    np.testing.assert_array_equal(sent[0], np.radians(SMALL.start_deg))


# -- the learned field ---------------------------------------------------------------------------
def test_policy_step_is_pure_and_follows_the_weights(env: Armar3Arm) -> None:
    """policy_step: eqs. 1-3 from the weights, step_length long where something is learned,
    zero where nothing is; it draws no random number and leaves weights and stream alone."""
    from reach_rl_ros.core.actions import action_deltas

    loop, _ = drive_in_process(LEARNS, env, TARGET, 4)
    agent = loop.agent
    states = np.array([s.units_from for s in list(loop.observed)[::50]] + [[9999.0] * 4])
    streams = agent.streams
    stream = (streams._next.copy(), streams._buffer.copy(),
              [g.bit_generator.state for g in streams._rngs])
    weights = agent.weights().copy()
    steps, learned = agent.policy_step(states)
    again, _ = agent.policy_step(states)
    np.testing.assert_array_equal(steps, again)
    np.testing.assert_array_equal(agent.weights(), weights)
    np.testing.assert_array_equal(streams._next, stream[0])
    np.testing.assert_array_equal(streams._buffer, stream[1])
    assert [g.bit_generator.state for g in streams._rngs] == stream[2]
    assert learned[:-1].any()
    lengths = np.linalg.norm(steps, axis=1)
    np.testing.assert_allclose(lengths[learned], LEARNS.action.step_length)
    assert not steps[~learned].any()
    row = int(np.flatnonzero(learned)[0])  # the signs follow Δ = Q(increase) − Q(decrease)
    active = agent.index.active(np.array([0]), states[row][None])
    delta = action_deltas(agent.q.q_values_flat(active))[0]
    np.testing.assert_array_equal(np.sign(steps[row]), np.sign(delta))


def test_policy_step_changes_no_later_proposal() -> None:
    """Asking policy_step between trials leaves the agent's next proposals as without it
    (binary kernels and gaussian ones, whose firing it does not draw)."""
    for kernels in (SMALL.kernels, KernelConfig(count=500, activation="gaussian")):
        cfg = dataclasses.replace(SMALL, kernels=kernels)
        a, b = (ReachingAgent(cfg.seed, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                              cfg.path_limit) for _ in range(2))
        start = cfg.bounds().to_units(np.asarray(cfg.start_deg))
        steps, _ = b.policy_step(np.vstack([start, start + 100.0]))
        assert steps.shape == (2, 4)
        a.begin_trial(start, 1.0)
        b.begin_trial(start, 1.0)
        for _ in range(3):
            np.testing.assert_array_equal(a.propose(), b.propose())
            b.policy_step(start[None])


def test_policy_field_draws_arrows_from_observed_hands(env: Armar3Arm) -> None:
    """The field's tails are measured hand positions; each arrow is about one step long in
    the arm's space (a fit of the nearby observed hand displacements) and arrows exist only
    where something is learned."""
    loop, _ = drive_in_process(LEARNS, env, TARGET, 4)
    field = loop.policy_field()
    assert 0 < len(field) <= 48
    hands = np.array([s.hand_from for s in loop.observed])
    moves = np.array([np.linalg.norm(s.hand_to - s.hand_from) for s in loop.observed])
    for tail, head in field:
        assert np.min(np.linalg.norm(hands - tail, axis=1)) == 0.0
        assert np.linalg.norm(head - tail) < 5 * moves.max()
    heads = np.array([h - t for t, h in field])
    assert np.linalg.norm(heads, axis=1).mean() > 0.2 * np.median(moves)
    assert loop.policy_field(0) == []
    empty = LearnerLoop(SMALL, lambda r: None, lambda r: None)
    assert empty.policy_field() == []


# -- target_mode field ----------------------------------------------------------------------------
FIELD = dataclasses.replace(LEARNS, target_mode="field", target_field=LearnerFieldConfig(
    count=20_000), autosave=False, load_on_start=False)
NEAR = TARGET + np.array([0.05, 0.0, -0.03])
OTHER = np.array([0.35, -0.45, 1.2])


def test_field_mode_learns_every_target_on_one_field_of_fixed_size(env: Armar3Arm) -> None:
    loop, results = drive_in_process(FIELD, env, TARGET, 2, next_targets=[OTHER, NEAR])
    assert len(results) == 6 and loop.field is not None
    loop.field.keep()  # the last target's trials into the field
    field = loop.field.field
    assert loop.agent is loop.field.agent and loop.targets_known == 3
    assert field.memory_bytes == 20_000 * (7 + 1 + 4 * 2) * 8  # whatever the targets
    assert field.weights.any()
    assert 0 < field.familiarity(NEAR) <= 1 and field.familiarity(np.array([3.0, 3, 3])) == 0
    assert loop.target_name != "default" and "field of 20000 kernels" in loop.describe_learning()
    # the same again: the field's layout and every slice agent's stream follow the seed
    again, same = drive_in_process(FIELD, env, TARGET, 2, next_targets=[OTHER, NEAR])
    assert [(r.steps, r.reached) for r in same] == [(r.steps, r.reached) for r in results]
    again.field.keep()
    np.testing.assert_array_equal(again.field.field.weights, field.weights)


def test_field_mode_saves_and_loads_its_field_and_refuses_other_files(
        env: Armar3Arm, tmp_path) -> None:
    config = dataclasses.replace(FIELD, weights_dir=str(tmp_path))
    loop, _ = drive_in_process(config, env, TARGET, 2)
    path = loop.save_weights()
    fresh = LearnerLoop(config, lambda c: None, lambda r: None)
    assert fresh.field is not None and not fresh.field.field.weights.any()
    fresh.load_file(path)
    np.testing.assert_array_equal(fresh.field.field.weights, loop.field.field.weights)
    # the memory of postures is saved and loaded with the field
    assert loop.field.memory.remembered > 1
    np.testing.assert_array_equal(fresh.field.memory.rows(), loop.field.memory.rows())
    per_target = LearnerLoop(dataclasses.replace(SMALL, weights_dir=str(tmp_path)),
                             lambda c: None, lambda r: None)
    with pytest.raises(ValueError, match="is not a reach_rl_ros weights file"):
        per_target.load_file(path)  # a field is no per-target weights file
    other = dataclasses.replace(config, weights_file="per_target.npz")
    per_target.agent.save(tmp_path / other.weights_file)
    before = fresh.field.field.weights.copy()
    with pytest.raises(ValueError, match="not a target-field weights file"):
        LearnerLoop(other, lambda c: None, lambda r: None).load_file(
            tmp_path / other.weights_file)
    reseeded = LearnerLoop(dataclasses.replace(config, seed=4), lambda c: None, lambda r: None)
    with pytest.raises(ValueError, match="layout differs"):
        reseeded.load_file(path)
    assert not reseeded.field.field.weights.any()
    np.testing.assert_array_equal(fresh.field.field.weights, before)


def test_in_field_mode_the_coach_leads_only_where_the_field_does_not_know_the_way(
        env: Armar3Arm) -> None:
    """Coached mode stays on across targets: a target the field knows (NEAR, next to the one
    learned) is learned alone; one it does not (far away, OTHER) is coached again. (Without
    the memory of postures, which would lead NEAR's first trial: the next test.)"""
    config = dataclasses.replace(FIELD, mode="coached", coaching=dataclasses.replace(
        FIELD.coaching, trials=2), target_field=dataclasses.replace(
        FIELD.target_field, memory_leads=False))  # coach_below_familiarity at its default
    loop, results = drive_in_process(config, env, TARGET, 3, coach=_coach(),
                                     next_targets=[NEAR, OTHER])
    assert loop.field is not None
    phases = [r.phase for r in results]
    assert phases[:3] == ["coached", "coached", "learn"]
    assert phases[3:6] == ["learn"] * 3
    assert phases[6:] == ["coached", "coached", "learn"]
    assert loop.config.mode == "coached"
    never = dataclasses.replace(config, target_field=dataclasses.replace(
        config.target_field, coach_below_familiarity=0.0))
    _, alone = drive_in_process(never, env, TARGET, 2, coach=_coach())
    assert [r.phase for r in alone] == ["learn", "learn"]


def test_in_field_mode_the_memory_leads_a_new_targets_first_trial_where_it_knows_the_way(
        env: Armar3Arm) -> None:
    """A target near one learned (NEAR): a posture the hand touched it in is remembered, and
    its first trial goes straight there (phase "remembered"), much shorter than the field's
    own first trial without the memory; the trials after it are the field's alone. A target
    the memory holds nothing for (far away, OTHER) is met by the field alone."""
    loop, results = drive_in_process(FIELD, env, TARGET, 3, next_targets=[NEAR, OTHER])
    assert loop.field is not None and loop.field.memory is not None
    phases = [r.phase for r in results]
    assert phases[:3] == ["learn"] * 3  # nothing remembered touches the first target yet
    assert phases[3:6] == ["remembered", "learn", "learn"]
    assert phases[6:] == ["learn"] * 3
    assert loop.field.memory.knows(OTHER)  # now it has touched it
    led = results[3]
    assert led.reached
    without = dataclasses.replace(FIELD, target_field=dataclasses.replace(
        FIELD.target_field, memory_leads=False))
    _, alone = drive_in_process(without, env, TARGET, 3, next_targets=[NEAR])
    assert alone[3].phase == "learn" and led.steps < alone[3].steps
    assert "postures remembered" in loop.describe_learning()


def test_the_memory_leads_on_to_its_touching_posture_where_the_arm_refuses_the_planned_one(
        env: Armar3Arm, monkeypatch: pytest.MonkeyPatch) -> None:
    """NEAR's first way is made one the arm cannot realise (the planned posture at 9000 units
    on every axis): the led steps toward it are refused, and the memory leads on to the
    remembered touching posture, which touches; with that way alone, the refusal hands the
    trial over to the learner."""
    unreachable = np.full(4, 9000.0)
    assert not env.feasible(unreachable[None])[0]
    original = PostureMemory.ways
    runs = {}
    for keep_touching in (True, False):
        def ways(memory: PostureMemory, target: np.ndarray,
                 keep: bool = keep_touching) -> list[PostureGoal]:
            found = original(memory, target)
            if not np.allclose(target, NEAR):
                return found
            return [PostureGoal(unreachable, memory.step_length), *(found[-1:] if keep else [])]

        monkeypatch.setattr(PostureMemory, "ways", ways)
        logged: list[str] = []
        _, results = drive_in_process(FIELD, env, TARGET, 3, next_targets=[NEAR],
                                      log=lambda _level, text, into=logged: into.append(text))
        runs[keep_touching] = (results[3], logged)
    led, logged = runs[True]
    assert led.phase == "remembered" and led.reached
    assert any("refused: it leads on to the remembered touching posture" in t for t in logged)
    assert not any("the learner goes on alone" in t for t in logged)
    alone, logged = runs[False]
    assert alone.phase == "remembered"
    assert any("refused: the learner goes on alone" in t for t in logged)


def test_memory_plans_and_the_target_radius_change_at_run_time() -> None:
    rec = Recorder(FIELD)
    memory = rec.loop.field.memory
    assert memory.plan_within is not None
    np.testing.assert_array_equal(memory.plan_within[1], rec.loop.agent.high)
    off = dataclasses.replace(FIELD, target_field=dataclasses.replace(
        FIELD.target_field, memory_plans=False))
    rec.loop.set_config(off, 0.0)
    assert memory.plan_within is None
    rec.loop.set_config(dataclasses.replace(FIELD, target_radius=0.05), 0.1)
    assert memory.plan_within is not None and memory.radius == memory.reach == 0.05


def test_field_mode_drops_a_target_no_kernel_reaches() -> None:
    rec = Recorder(FIELD)
    rec.loop.set_target(TARGET, 0.0)
    name = rec.loop.target_name
    far = FIELD.target_field.box_high + np.array([1.0, 0.0, 0.0])  # within the workspace
    with pytest.raises(InputError, match="no kernel of the field reaches"):
        rec.loop.set_target(far, 1.0)
    assert rec.loop.target_name == name and np.array_equal(rec.loop.target, TARGET)


def test_a_coach_that_arrives_short_of_the_target_hands_the_trial_over(env: Armar3Arm) -> None:
    """With coaching.hand_over_below the learner finishes a coached trial where the
    natural-posture coach stops at its posture short of the target (this one: the coach alone
    runs out its 100 coached steps); with 0, the report's, the coach leads to the end."""
    target = np.array([0.0826, -0.3631, 0.7987])
    runs = {}
    for share in (0.0, 0.05):
        config = dataclasses.replace(SMALL, mode="coached", coaching=dataclasses.replace(
            SMALL.coaching, trials=1, hand_over_below=share))
        coach = CoachLoop(CoachNodeConfig())
        coach.set_target(target)
        runs[share] = drive_in_process(config, env, target, 1, coach=coach)[1][0]
    assert runs[0.0].phase == runs[0.05].phase == "coached"
    assert not runs[0.0].reached and runs[0.0].steps == SMALL.coaching.max_steps
    assert runs[0.05].reached and runs[0.05].steps < SMALL.coaching.max_steps
    # a coach that has led max_steps steps without a touch hands over too (and ends the
    # trial there without the hand-over)
    short = dataclasses.replace(SMALL.coaching, trials=1, max_steps=4)
    for share, ended in ((0.0, True), (0.05, False)):
        coach = CoachLoop(CoachNodeConfig())
        coach.set_target(target)
        config = dataclasses.replace(SMALL, mode="coached", coaching=dataclasses.replace(
            short, hand_over_below=share))
        result = drive_in_process(config, env, target, 1, coach=coach)[1][0]
        assert (result.steps == 4) == ended and result.phase == "coached"


def test_field_mode_refuses_gaussian_kernels() -> None:
    with pytest.raises(ConfigError, match=r"needs kernels\.activation binary"):
        dataclasses.replace(FIELD, kernels=KernelConfig(count=2000, activation="gaussian"))

"""reach_rl_ros.learner_loop: the learner node's logic, driven without ROS."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach_rl_ros.agent import ReachingAgent, TrialResult, run_trials
from reach_rl_ros.config import Armar3Config, KernelConfig, PathLimitConfig
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.learner_loop import LearnerLoop, drive_in_process
from reach_rl_ros.node_config import LearnerNodeConfig

SMALL = LearnerNodeConfig(seed=3, kernels=KernelConfig(count=2000),
                          path_limit=PathLimitConfig(initial=300))
TARGET = np.array(Armar3Config().target)


@pytest.fixture(scope="module")
def env() -> Armar3Arm:
    return Armar3Arm(Armar3Config())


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


def test_a_trial_starts_at_the_start_posture() -> None:
    rec = Recorder()
    loop = rec.loop
    start = np.radians(SMALL.start_deg)
    loop.on_measurement(np.zeros(4), np.zeros(3), 0.0)
    assert not rec.commands  # no target yet
    loop.set_target(TARGET, 0.0)
    np.testing.assert_array_equal(rec.commands[-1], start)
    loop.on_measurement(np.zeros(4), np.zeros(3), 0.1)  # not there yet
    assert len(rec.commands) == 1 and not loop.agent.in_trial
    loop.on_tick(SMALL.step_timeout_s + 0.2)  # the start was not reached in time: again
    assert len(rec.commands) == 2
    loop.on_measurement(start, np.zeros(3), 2.5)
    assert loop.agent.in_trial and len(rec.commands) == 3  # the first step


def _in_trial(rec: Recorder) -> np.ndarray:
    start = np.radians(SMALL.start_deg)
    rec.loop.set_target(TARGET, 0.0)
    rec.loop.on_measurement(start, np.array([0.3, 0.5, 1.1]), 0.0)
    assert rec.loop.agent.in_trial
    return start


def test_an_unmoved_arm_means_a_retry_and_a_refusal_retries_at_once() -> None:
    rec = Recorder()
    start = _in_trial(rec)
    first = rec.commands[-1]
    rec.loop.on_measurement(start, np.array([0.3, 0.5, 1.1]), 0.01)  # stale: keep waiting
    assert rec.commands[-1] is first
    rec.loop.on_tick(SMALL.settle_time_s + 0.02)  # stopped where it was: retry
    retry = rec.commands[-1]
    assert retry is not first and not np.array_equal(retry, first)
    rec.loop.on_refused(first, 0.6)  # an old refusal: ignored
    assert rec.commands[-1] is retry
    rec.loop.on_refused(retry, 0.6)  # the refusal of the command we wait for: retry now
    assert rec.commands[-1] is not retry
    assert not rec.trials


def test_a_reached_command_is_observed_and_the_next_one_sent() -> None:
    rec = Recorder()
    _in_trial(rec)
    first = rec.commands[-1]
    steps_before = rec.loop.agent._steps
    rec.loop.on_measurement(first + 1e-6, np.array([0.3, 0.52, 1.12]), 0.01)
    assert rec.loop.agent._steps == steps_before + 1
    assert len(rec.commands) == 3 and not np.array_equal(rec.commands[-1], first)


def test_touching_ends_the_trial_and_max_trials_stops() -> None:
    rec = Recorder(dataclasses.replace(SMALL, max_trials=1))
    _in_trial(rec)
    rec.loop.on_measurement(rec.commands[-1], TARGET + 0.01, 0.01)  # the hand in the sphere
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
        loop.on_measurement(np.array([0.1, 0.2, 0.3]), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="measurement"):
        loop.on_measurement(np.zeros(4), np.array([np.inf, 0, 0]), 0.0)


def test_exploit_mode_steps_without_learning() -> None:
    def approach(rec: Recorder) -> None:
        for i in range(5):  # the hand comes closer every step (reward D > 0), never touching
            hand = TARGET + np.array([0.3 - 0.02 * i, 0.0, 0.0])
            rec.loop.on_measurement(rec.commands[-1], hand, 0.01 * (i + 1))

    exploit = Recorder(dataclasses.replace(SMALL, mode="exploit"))
    _in_trial(exploit)
    approach(exploit)
    assert exploit.loop.agent._steps == 5
    assert not exploit.loop.agent.weights().any()
    learn = Recorder()
    _in_trial(learn)
    approach(learn)
    assert learn.loop.agent.weights().any()  # the same steps in learn mode do learn

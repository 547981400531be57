"""The protocol runner: summaries, independence from --jobs and batching, start/goal swap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env, run_condition, shortest_path_for, swapped

SMALL = {"kernels.count": 2000, "protocol.repeats": 3, "protocol.train_trials": 4,
         "protocol.test_trials": 3, "path_limit.initial": 300}


def small_config(**extra: object) -> ExperimentConfig:
    return ExperimentConfig().with_overrides({**SMALL, **extra})


def test_result_has_the_contract_fields() -> None:
    result = run_condition(small_config())
    assert set(result) >= {"config", "runs", "summary", "timing"}
    summary = result["summary"]
    for key in ("test_mean_steps", "test_success_rate", "first_success_trial_median",
                "optimal_steps", "steps_over_optimal", "first_good_trial_median"):
        assert key in summary
    assert len(result["runs"]) == 3
    trials = result["runs"][0]["trials"]
    assert [t["phase"] for t in trials] == ["train"] * 4 + ["test"] * 3
    assert all(set(t) == {"trial", "phase", "steps", "reached", "path_limit", "return"}
               for t in trials)
    # Every repeat has 3 test trials, so the pooled rate is the mean of the repeats' rates and
    # a whole number of the 9 test trials.
    per_repeat = summary["test_success_rate_per_repeat"]
    assert summary["test_success_rate"] == pytest.approx(per_repeat["mean"])
    assert per_repeat["min"] <= summary["test_success_rate"] <= per_repeat["max"]
    assert 9 * summary["test_success_rate"] == pytest.approx(
        round(9 * summary["test_success_rate"]))
    assert summary["optimal_steps"] > 0
    assert summary["steps_over_optimal"] == pytest.approx(
        summary["test_mean_steps"] / summary["optimal_steps"])


def test_summary_numbers_follow_from_the_runs() -> None:
    result = run_condition(small_config())
    test = [t for run in result["runs"] for t in run["trials"] if t["phase"] == "test"]
    reached = [t["steps"] for t in test if t["reached"]]
    assert result["summary"]["test_success_rate"] == pytest.approx(len(reached) / len(test))
    if reached:
        assert result["summary"]["test_mean_steps"] == pytest.approx(np.mean(reached))
    else:
        assert math.isnan(result["summary"]["test_mean_steps"])


def test_results_do_not_depend_on_jobs_or_chunking() -> None:
    config = small_config()
    one = run_condition(config, jobs=1, chunk_size=3)["runs"]
    split = run_condition(config, jobs=2, chunk_size=1)["runs"]
    assert one == split


def test_seed_changes_the_run() -> None:
    a = run_condition(small_config())["runs"]
    b = run_condition(small_config(**{"protocol.seed": 1}))["runs"]
    assert a != b


def test_shortest_path_touches_the_target_and_beats_random_touching_postures() -> None:
    config = ExperimentConfig()
    env = make_env(config)
    shortest = shortest_path_for(config)
    assert env.distance(shortest.posture[None])[0] <= env.radius * (1 + 1e-6)
    rng = np.random.default_rng(3)
    postures = rng.uniform(env.low, env.high, size=(200000, 4))
    touching = postures[env.distance(postures) <= env.radius]
    assert touching.shape[0] > 10
    assert shortest.distance <= np.linalg.norm(touching - env.start, axis=1).min() + 1e-6


def test_swapped_task_starts_touching_the_old_goal_and_aims_at_the_old_start() -> None:
    config = ExperimentConfig()
    env = make_env(config)
    swap = swapped(config)
    new_env = make_env(swap)
    assert np.allclose(new_env.target, env.hand(env.start[None])[0])
    assert env.distance(new_env.start[None])[0] <= env.radius * (1 + 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_default_condition_meets_the_papers_bar(seed: int) -> None:
    # Issue "Foundation": reward D + constraint punishment 35 over 50 repeats, ≤ 14 mean test
    # steps and ≥ 90 % success, with the paper-faithful default (step 400, μ 0.97, γ 0.4).
    # Measured 2026-12-15: 12.3, 13.7, 13.4, 13.4 steps and 96.8, 94.7, 96.0, 95.2 % on seeds
    # 0-3, 0 or 1 repeat diverged (docs/RESULTS.md, "The paper-faithful learner"). About a
    # second on the compiled engine.
    config = ExperimentConfig().with_overrides({"protocol.seed": seed})
    assert (config.reward.structure, config.reward.punishment_max) == ("D", 35.0)
    assert config.learning.learning_rate < 1.0 and config.learning.discount < 1.0
    summary = run_condition(config, jobs=1)["summary"]
    assert summary["test_mean_steps"] <= 14.0, summary["test_mean_steps"]
    assert summary["test_success_rate"] >= 0.90, summary["test_success_rate"]
    assert summary["diverged_repeats"] <= 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_beyond_paper_learner_meets_the_bar_without_a_diverged_repeat(seed: int) -> None:
    # μ = 1, γ = 0 (config.presets.BEYOND_PAPER_LEARNER, the default until 2026-12-15).
    # Measured 2026-12-13: seed 0 11.5 steps, 97.2 %; seed 1 10.6 steps, 98.2 % (docs/RESULTS.md,
    # "Seeds, step length and μ"), no repeat diverged.
    from reach_rl_ros.config.presets import BEYOND_PAPER_LEARNER

    config = ExperimentConfig().with_overrides({**BEYOND_PAPER_LEARNER.overrides,
                                                "protocol.seed": seed})
    summary = run_condition(config, jobs=1)["summary"]
    assert summary["test_mean_steps"] <= 14.0, summary["test_mean_steps"]
    assert summary["test_success_rate"] >= 0.90, summary["test_success_rate"]
    assert summary["diverged_repeats"] == 0


@pytest.mark.slow
def test_touch_only_learns_clearly_worse_than_the_approach_reward() -> None:
    # Fig. 5 A/B: without a distance reward (A) far fewer test trials reach the target, on far
    # longer paths. Measured 2026-12-15 (μ 0.97, γ 0.4), 10 repeats, no punishment: A 27.3 % in
    # 441.5 steps, D 95.0 % in 68.4 steps (a long tail without the punishment; with μ 1, γ 0 it
    # was A 32.7 % in 230.7 steps, D 99.1 % in 14.5 steps).
    def run(structure: str) -> dict[str, float]:
        config = ExperimentConfig().with_overrides({"protocol.repeats": 10,
                                                    "reward.structure": structure,
                                                    "reward.punishment_max": 0.0})
        return run_condition(config)["summary"]

    touch, approach = run("A"), run("D")
    assert touch["test_success_rate"] < approach["test_success_rate"] - 0.4
    assert touch["test_mean_steps"] > 5 * approach["test_mean_steps"]


@pytest.mark.slow
def test_the_short_path_setting_reaches_the_hardest_goal_near_the_shortest_path() -> None:
    # Issue 15's path goal on the hardest of its six goals, (-1.2, -0.6, 0.6): μ 1, γ 0, c 1.0,
    # step 30, punishment 35 and reward D's ramp to 4 (ours). Measured 2026-12-18, seed 0:
    # 1.296 x the shortest, 99.1 %, no repeat diverged; with the paper's offset 3 (10 repeats
    # here) the learners stall where D pays nothing: 22.6 x and 58 % over 50 repeats
    # (docs/RESULTS.md, "The long tail and the path ratio"). About 6 s on the compiled engine.
    setting = {"learning.learning_rate": 1.0, "learning.discount": 0.0,
               "action.smoothing": 1.0, "action.step_length": 30.0,
               "reward.punishment_max": 35.0, "reward.distance_offset": 4.0,
               "paper_arm.target": [-1.2, -0.6, 0.6]}
    ramp4 = run_condition(ExperimentConfig().with_overrides(setting), jobs=1)["summary"]
    assert ramp4["test_mean_steps"] / ramp4["optimal_steps"] <= 1.3, ramp4["test_mean_steps"]
    assert ramp4["test_success_rate"] >= 0.97, ramp4["test_success_rate"]
    assert ramp4["diverged_repeats"] == 0
    paper_ramp = run_condition(ExperimentConfig().with_overrides(
        {**setting, "reward.distance_offset": 3.0, "protocol.repeats": 10}), jobs=1)["summary"]
    assert paper_ramp["test_mean_steps"] > 3 * ramp4["test_mean_steps"], paper_ramp

"""reach_rl_ros.experiments.generalize and `reach-rl generalize`: held-out targets after a
few trained ones, on the paper arm (small, so that the test stays quick)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from reach_rl_ros.cli import main
from reach_rl_ros.config import ExperimentConfig, GeneralizeConfig, KernelConfig
from reach_rl_ros.experiments.generalize import (
    reachable_hands,
    run_seed,
    summarise,
    target_box,
)
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.target_field import TargetField

CONFIG = ExperimentConfig(env="paper-arm").with_overrides({"path_limit.initial": 200})
SMALL = GeneralizeConfig(train_targets=2, trials_per_target=2, test_targets=2, test_trials=2,
                         field=KernelConfig(count=5000, diameter_min=4000.0,
                                            diameter_max=7000.0))


def test_a_run_is_the_seeds_and_held_out_targets_keep_nothing(monkeypatch) -> None:
    kept = []
    original = TargetField.keep
    monkeypatch.setattr(TargetField, "keep",
                        lambda self, sliced: kept.append(sliced) or original(self, sliced))
    first, again, other = (run_seed(CONFIG, SMALL, seed) for seed in (3, 3, 4))
    # only training targets go back into the field: held-out ones do not teach each other
    assert len(kept) == 3 * SMALL.train_targets
    assert first == again
    assert run_seed(CONFIG, SMALL, 3, target_box(make_env(CONFIG))) == first  # box given once
    assert first["test"] != other["test"] and first["train_targets"] != other["train_targets"]
    assert first["train_trials"] == 4
    held_out = [row["target"] for row in first["test"]]
    assert not any(t in first["train_targets"] for t in held_out)
    for row in first["test"]:
        assert row["optimal_steps"] > 0 and row["field_kernels"] > 0
        for learner in ("field", "per_target"):
            assert len(row[learner]["steps"]) == SMALL.test_trials
    summary = summarise([first])
    assert summary["held_out_targets"] == 2
    assert 0.0 <= summary["first_trial_success"] <= 1.0


def test_targets_are_reachable_and_away_from_the_start() -> None:
    env = make_env(CONFIG)
    hands = reachable_hands(env, 200, np.random.default_rng(0), min_start_distance=0.5)
    start = env.hand(np.asarray(env.start, dtype=float)[None])[0]
    assert hands.shape == (200, 3)
    assert np.all(np.linalg.norm(hands - start, axis=1) >= 0.5)
    close = reachable_hands(env, 200, np.random.default_rng(0), min_start_distance=0.0)
    assert np.all(np.linalg.norm(close - start, axis=1) > env.radius)  # none touched at once
    assert np.all(np.linalg.norm(hands, axis=1) <= 2.0 + 1e-9)  # the arm's two unit segments


def test_the_command_writes_the_contract_summary_and_the_figure(tmp_path: Path) -> None:
    out, figure = tmp_path / "g.json", tmp_path / "g.png"
    code = main(["generalize", "--env", "paper-arm", "--seeds", "2", "--train-targets", "2",
                 "--trials-per-target", "2", "--test-targets", "2", "--test-trials", "1",
                 "--field-kernels", "5000", "--jobs", "1", "--quiet",
                 "--set", "path_limit.initial=200", "--out", str(out), "--plot", str(figure)])
    assert code == 0
    summary = json.loads(out.read_text())["summary"]
    for key in ("first_trial_success", "first_trial_steps_over_optimal", "test_success",
                "train_trials_total", "memory_bytes"):
        assert key in summary, key
    assert summary["train_trials_total"] == 4 and summary["seeds"] == 2
    assert summary["memory_bytes"] == 5000 * (7 + 1 + 8) * 8
    assert summary["per_target"]["held_out_targets"] == 4
    assert figure.stat().st_size > 10_000
    assert main(["generalize", "--env", "paper-arm", "--seeds", "0"]) == 2


def test_the_coach_alone_walks_to_the_natural_posture_on_the_robot_arm() -> None:
    """On ARMAR-III the natural-posture coach alone reaches the demo's target in a few more
    steps than the shortest path (it steps straight in kernel units toward a posture that
    is not the nearest touching one); on the paper arm there is no such coach."""
    from reach_rl_ros.experiments.generalize import coach_alone, optimal_steps

    assert coach_alone(make_env(CONFIG), CONFIG, np.zeros(3)) is None
    robot = ExperimentConfig(env="armar3")
    env = make_env(robot)
    result = coach_alone(env, robot, np.asarray(env.target))
    assert result is not None and result.reached
    assert optimal_steps(env, robot) <= result.steps <= 3 * optimal_steps(env, robot)
    unreachable = coach_alone(env, robot, np.array([3.0, 0.0, 1.4]))  # 2.4 m from the shoulder
    assert unreachable is not None and not unreachable.reached

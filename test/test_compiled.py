"""The compiled engine (reach_rl_ros.learners.compiled) computes exactly what the numpy loop does.

Records, weights, the undo journal and the random streams must agree bit for bit after a run,
on every option the engine supports; where it does not apply, "auto" takes numpy and
"compiled" says why.
"""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config.components import ConfigError, ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env, run_condition
from reach_rl_ros.learners.batch import LearnerBatch, select_engine
from reach_rl_ros.learners.records import TrialRecords

pytest.importorskip("numba")

SMALL = {"kernels.count": 2000, "path_limit.initial": 100, "protocol.train_trials": 10,
         "protocol.test_trials": 6}

CONFIGS = {
    "default D+35": {},
    "A touch only, gamma 0.3": {"reward.structure": "A", "learning.discount": 0.3},
    "B": {"reward.structure": "B", "reward.punishment_max": 0.0},
    "C": {"reward.structure": "C"},
    "D_const": {"reward.structure": "D_const"},
    "D_away threshold": {"reward.structure": "D_away", "reward.away_threshold": 0.05},
    "D_away": {"reward.structure": "D_away"},
    "E": {"reward.structure": "E"},
    "no touch bonus": {"reward.touch_bonus": False},
    "shared punishment": {"reward.punishment_mode": "shared", "reward.punishment_max": 100.0},
    "mean rule": {"learning.update_rule": "mean"},
    "gamma 0.5, bootstrap at touch": {"learning.discount": 0.5,
                                      "learning.bootstrap_at_touch": True},
    "swept touch": {"paper_arm.touch_detection": "swept"},
    "fixed limit": {"path_limit.fixed": True, "path_limit.initial": 60},
    "no undo": {"path_limit.undo_failed": False},
    "frozen test phase": {"protocol.learn_during_test": False},
    "per-component noise": {"action.noise_model": "per_component"},
    "no noise, smooth intended": {"action.noise_fraction": 0.0,
                                  "action.smooth_with": "intended"},
    "few retries, start at a border": {"action.max_retries": 1,
                                       "paper_arm.start_deg": [1.0, 359.0, 200.0, 2.0]},
    "brute-force index, big kernels": {"kernels.index": "brute_force",
                                       "kernels.diameter_min": 3000.0,
                                       "kernels.diameter_max": 5000.0},
}


def _batch(config: ExperimentConfig, learners: int = 3) -> LearnerBatch:
    return LearnerBatch(make_env(config), [(4, i) for i in range(learners)], config.kernels,
                        config.action, config.learning, config.reward, config.path_limit)


def _learn(config: ExperimentConfig) -> np.ndarray:
    p = config.protocol
    return np.concatenate([np.ones(p.train_trials, dtype=bool),
                           np.full(p.test_trials, p.learn_during_test)])


def _assert_same(a: LearnerBatch, rec_a: TrialRecords, b: LearnerBatch,
                 rec_b: TrialRecords) -> None:
    for name in ("steps", "reached", "path_limit", "returns", "retries", "learned"):
        np.testing.assert_array_equal(getattr(rec_a, name), getattr(rec_b, name), err_msg=name)
    assert np.array_equal(a.q.weights, b.q.weights)
    assert np.array_equal(a.q._dirty, b.q._dirty)
    assert np.array_equal(a.q._backup[a.q._dirty], b.q._backup[b.q._dirty])
    assert np.array_equal(a.streams._buffer, b.streams._buffer)
    assert np.array_equal(a.streams._next, b.streams._next)
    for x, y in zip(a.streams._rngs, b.streams._rngs):
        assert x.bit_generator.state == y.bit_generator.state


def _both(overrides: dict) -> tuple[LearnerBatch, TrialRecords, LearnerBatch, TrialRecords]:
    config = ExperimentConfig().with_overrides({**SMALL, **overrides})
    learn = _learn(config)
    reference, fast = _batch(config), _batch(config)
    rec_ref = reference.run(learn.size, learn=learn, engine="numpy")
    rec_fast = fast.run(learn.size, learn=learn, engine="compiled")
    assert (reference.last_engine, fast.last_engine) == ("numpy", "compiled")
    return reference, rec_ref, fast, rec_fast


@pytest.mark.parametrize("overrides", CONFIGS.values(), ids=CONFIGS.keys())
def test_compiled_equals_numpy_bit_for_bit(overrides: dict) -> None:
    _assert_same(*_both(overrides))


def test_the_configurations_exercise_every_branch_of_a_trial() -> None:
    """The comparisons above mean something only if the runs succeed, fail (and are undone),
    retry at borders and refill the normal buffers; this fails if the small setting stops
    covering that."""
    seen = {"reached": 0, "failed": 0, "retries": 0, "refilled": 0}
    for overrides in (CONFIGS["default D+35"], CONFIGS["few retries, start at a border"],
                      CONFIGS["A touch only, gamma 0.3"]):
        _, _, fast, rec = _both(overrides)
        seen["reached"] += int(rec.reached.sum())
        seen["failed"] += int((~rec.reached).sum())
        seen["retries"] += int(rec.retries.sum())
        seen["refilled"] += int(rec.steps.sum(axis=1).max() > fast.streams._block)
    assert all(seen.values()), seen


def test_a_second_run_continues_where_the_first_left_off() -> None:
    config = ExperimentConfig().with_overrides(SMALL)
    reference, fast = _batch(config), _batch(config)
    for _ in range(2):
        rec_ref = reference.run(6, engine="numpy")
        rec_fast = fast.run(6, engine="compiled")
        _assert_same(reference, rec_ref, fast, rec_fast)


def test_a_whole_condition_is_identical_and_reproducible() -> None:
    config = ExperimentConfig().with_overrides({**SMALL, "protocol.repeats": 4})
    fast = run_condition(config.with_overrides({"protocol.engine": "compiled"}))
    again = run_condition(config.with_overrides({"protocol.engine": "auto"}), chunk_size=1)
    slow = run_condition(config.with_overrides({"protocol.engine": "numpy"}))
    assert fast["timing"]["engines"] == ["compiled"] == again["timing"]["engines"]
    assert slow["timing"]["engines"] == ["numpy"]
    assert fast["runs"] == again["runs"] == slow["runs"]
    assert fast["summary"] == slow["summary"]


def test_auto_takes_numpy_where_the_compiled_engine_does_not_apply() -> None:
    arena = ExperimentConfig(env="arena2d").with_overrides({"kernels.count": 100})
    batch = _batch(arena, learners=1)
    assert select_engine("auto", batch, None) == "numpy"
    with pytest.raises(ValueError, match="paper arm only, not Arena2D"):
        select_engine("compiled", batch, None)
    gaussian = _batch(ExperimentConfig().with_overrides(
        {**SMALL, "kernels.activation": "gaussian"}), learners=1)
    with pytest.raises(ValueError, match="binary kernels only"):
        select_engine("compiled", gaussian, None)
    paper = _batch(ExperimentConfig().with_overrides(SMALL), learners=1)
    assert select_engine("auto", paper, None) == "compiled"
    assert select_engine("auto", paper, 0) == "numpy"  # traced paths: numpy records them
    with pytest.raises(ValueError, match="does not trace"):
        paper.run(2, trace_learner=0, engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        select_engine("fast", paper, None)


def test_engine_setting_is_checked_by_name() -> None:
    with pytest.raises(ConfigError, match=r"protocol\.engine"):
        ExperimentConfig().with_overrides({"protocol.engine": "gpu"})

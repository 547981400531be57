"""reach_rl_ros.learners.target_field: one field over posture and target, sliced per target."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reach_rl_ros.config import ExperimentConfig, KernelConfig
from reach_rl_ros.core.kernels import brute_force_active
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import run_trials
from reach_rl_ros.learners.posture_memory import PostureMemory
from reach_rl_ros.learners.target_field import (
    FIELD_SCHEMA_BEFORE_MEMORY,
    FieldLearner,
    TargetBox,
    TargetField,
)
from reach_rl_ros.learners.weights import write_array_member, write_atomically

FIELD = KernelConfig(count=20_000, diameter_min=4000.0, diameter_max=7000.0)
BOX = TargetBox(np.full(3, -2.0), np.full(3, 2.0))
CONFIG = ExperimentConfig(env="paper-arm")


def _field(seed: int = 0) -> TargetField:
    return TargetField(FIELD, 4, BOX, np.random.default_rng(seed))


def _agent(field: TargetField, target: np.ndarray, seed: object = (0, 0)):
    env = make_env(CONFIG)
    return field.agent_for(target, seed, CONFIG.action, CONFIG.learning, CONFIG.reward,
                           CONFIG.path_limit, env.low, env.high, env.radius)


def test_a_slice_agent_computes_the_fields_q_at_its_target() -> None:
    """The slice agent's Q (eq. 1, the mean weight over active kernels) at any posture is the
    7-D field's Q at (posture, target), computed over all of the field's kernels."""
    field = _field()
    rng = np.random.default_rng(1)
    field.weights[:] = rng.normal(size=field.weights.shape)
    target = np.array([0.3, 1.2, 0.9])
    sliced = _agent(field, target)
    postures = rng.uniform(0.0, 10000.0, (50, 4))
    agent = sliced.agent
    policy_q = [agent.q.q_values_flat(agent.index.active(np.array([0]), p[None]))
                for p in postures]
    units = BOX.to_units(target, FIELD.space_size)
    active = brute_force_active(field.layout, np.hstack([postures, np.tile(units, (50, 1))]))
    for row, q in zip(active, policy_q):
        if row.any():
            expected = field.weights[row].mean(axis=0).reshape(1, -1)
            np.testing.assert_allclose(q.reshape(1, -1), expected, rtol=1e-9, atol=1e-12)


def test_learning_goes_back_into_the_field_and_the_memory_stays() -> None:
    field = _field()
    before = field.memory_bytes
    env = make_env(CONFIG)
    target = np.asarray(env.target, dtype=float)
    sliced = _agent(field, target)
    assert not field.weights.any()
    run_trials(sliced.agent, env, 2)
    field.keep(sliced)
    kept = field.weights.copy()
    assert kept[sliced.ids].any() and not np.delete(kept, sliced.ids, axis=0).any()
    again = _agent(field, target, seed=(0, 1))  # a second visit starts where the first ended
    np.testing.assert_array_equal(again.agent.weights(), kept[again.ids])
    near = _agent(field, target + np.array([0.2, 0.0, 0.0]))
    shared = np.intersect1d(sliced.ids, near.ids)
    assert shared.size > 0.5 * sliced.ids.size  # a neighbour shares most kernels
    assert field.memory_bytes == before  # however many targets it has seen


def test_targets_the_field_cannot_take_are_refused() -> None:
    with pytest.raises(ValueError, match="no kernel of the field reaches"):
        _agent(_field(), np.array([400.0, 0.0, 0.0]))
    for low, high in (([0, 0, 0], [1, 1, 0]), ([0, 0], [1, 1]), ([0, 0, np.nan], [1, 1, 1])):
        with pytest.raises(ValueError, match="target box"):
            TargetBox(np.array(low, dtype=float), np.array(high, dtype=float))


def test_familiarity_counts_the_kernels_holding_learning_at_a_posture() -> None:
    field = _field()
    target = np.array([0.3, 1.2, 0.9])
    start = np.full(4, 5000.0)
    assert field.familiarity(target) == 0.0 and field.familiarity(target, start) == 0.0
    sliced = _agent(field, target)
    # the kernels the slice agent's own index finds active at the start
    at_start = sliced.ids[sliced.agent.index.active(np.array([0]), start[None]).ids]
    assert at_start.size > 1
    field.weights[at_start[: at_start.size // 2], 0, 0] = 1.0
    assert field.familiarity(target, start) == pytest.approx(
        (at_start.size // 2) / at_start.size)
    assert field.familiarity(target) == pytest.approx((at_start.size // 2) / sliced.ids.size)
    assert field.familiarity(np.array([400.0, 0.0, 0.0])) == 0.0  # no kernel reaches it


def test_a_field_file_loads_only_into_the_same_field(tmp_path) -> None:
    field = _field()
    field.weights[:] = np.random.default_rng(2).normal(size=field.weights.shape)
    path = tmp_path / "field.npz"
    field.save(path)
    same = _field()
    same.load(path)
    np.testing.assert_array_equal(same.weights, field.weights)
    other = _field(seed=1)
    with pytest.raises(ValueError, match="layout differs"):
        other.load(path)
    assert not other.weights.any()
    boxed = TargetField(FIELD, 4, TargetBox(np.full(3, -1.0), np.full(3, 1.0)),
                        np.random.default_rng(0))
    with pytest.raises(ValueError, match="box_high, box_low differ"):
        boxed.load(path)
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:5000])
    with pytest.raises(ValueError, match="damaged or truncated"):
        same.load(tmp_path / "cut.npz")
    np.testing.assert_array_equal(same.weights, field.weights)  # nothing changed


def test_a_field_learner_refuses_a_target_no_kernel_reaches_and_keeps_its_agent() -> None:
    learner = FieldLearner(_field(), 0)
    config = CONFIG
    args = (config.action, config.learning, config.reward, config.path_limit)
    learner.aim(np.array([0.3, 1.2, 0.9]), *args)
    agent = learner.agent
    with pytest.raises(ValueError, match="no kernel of the field reaches"):
        learner.aim(np.array([400.0, 0.0, 0.0]), *args)
    assert learner.agent is agent and learner.aims == 1


def _memory() -> PostureMemory:
    return PostureMemory(BOX.low, BOX.high, 0.1, 4, np.zeros(4), 0.42, 1.0, 400.0)


def test_a_field_file_holds_the_memory_of_postures_and_one_without_it_still_loads(
        tmp_path) -> None:
    field, memory = _field(), _memory()
    field.weights[:] = np.random.default_rng(2).normal(size=field.weights.shape)
    rng = np.random.default_rng(3)
    memory.observe(rng.uniform(0, 10_000, (300, 4)), rng.uniform(-1.9, 1.9, (300, 3)))
    path = tmp_path / "field.npz"
    field.save(path, memory)
    same, again = _field(), _memory()
    same.load(path, again)
    np.testing.assert_array_equal(same.weights, field.weights)
    np.testing.assert_array_equal(again.rows(), memory.rows())
    assert again.remembered == memory.remembered > 0
    # a memory of other cells refuses the file, and nothing changes
    coarse = PostureMemory(BOX.low, BOX.high, 0.2, 4, np.zeros(4), 0.42, 1.0, 400.0)
    with pytest.raises(ValueError, match="memory"):
        _field().load(path, coarse)
    assert coarse.remembered == 0
    # a file of the schema before the memory (reach_rl_ros.target_field/1) loads its weights
    with np.load(path) as saved:
        meta = {**json.loads(str(saved["meta"])), "schema": FIELD_SCHEMA_BEFORE_MEMORY}
    del meta["memory"]

    def members(archive) -> None:
        write_array_member(archive, "meta.npy", np.array(json.dumps(meta)))
        write_array_member(archive, "centers.npy", field.layout.centers)
        write_array_member(archive, "radii.npy", field.layout.radii)
        write_array_member(archive, "weights.npy", field.weights)

    older = tmp_path / "older.npz"
    write_atomically(older, members)
    loaded = _memory()
    loaded.set_rows(memory.rows())
    _field().load(older, loaded)
    assert loaded.remembered == 0  # the memory starts empty: the file had none


def test_memory_rows_that_do_not_fit_the_cells_are_refused() -> None:
    memory = _memory()
    memory.observe(np.ones((1, 4)), np.zeros((1, 3)))
    rows = memory.rows()
    another_cell = rows + np.eye(1, 8)  # the same hand, under the next cell's id
    for bad in (rows[:, :5], np.vstack([rows, rows]), another_cell,
                np.where(np.arange(8) == 5, np.nan, rows)):
        with pytest.raises(ValueError):
            memory.set_rows(bad)
        np.testing.assert_array_equal(memory.rows(), rows)  # nothing changed

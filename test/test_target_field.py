"""reach_rl_ros.learners.target_field: one field over posture and target, sliced per target."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config import ExperimentConfig, KernelConfig
from reach_rl_ros.core.kernels import brute_force_active
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import run_trials
from reach_rl_ros.learners.target_field import TargetBox, TargetField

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

"""reach_rl_ros.coaching.protocol: the coaching equations on hand-computed cases, the sign flip, the
protocol's bookkeeping and its determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach_rl_ros.coaching.protocol import (
    CoachingConfig,
    arena_defaults,
    coached_trial,
    coaching_defaults,
    convergence_trial,
    flip_negative,
    punishment,
    run_repeat,
    summarise_coaching,
)
from reach_rl_ros.config import ConfigError, ExperimentConfig
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.envs import Arena2D
from reach_rl_ros.learners.agent import ReachingAgent

STEP = 400.0


@pytest.mark.parametrize("env", ["paper-arm", "armar3"])
def test_coaching_uses_the_experiment_defaults_learner(env: str) -> None:
    # one learner for experiments, nodes and coaching: the paper-faithful step 400, μ 0.97,
    # γ 0.4 (until 2026-12-18 coaching kept step 250, μ 0.9, γ 0)
    config = coaching_defaults(env)
    assert config == ExperimentConfig(env=env)
    assert (config.action.step_length, config.learning.learning_rate,
            config.learning.discount) == (400.0, 0.97, 0.4)
    arena = coaching_defaults("arena2d")
    assert arena == arena_defaults()
    assert arena.learning == ExperimentConfig().learning
    assert (arena.action.step_length, arena.action.smoothing, arena.kernels.count) == (
        400.0, 0.9, 500)


def test_euclidean_punishment_is_the_norm_of_the_difference_for_every_direction() -> None:
    p = punishment(np.array([400.0, 0.0]), np.array([0.0, 300.0]), "euclidean", STEP)
    np.testing.assert_allclose(p, [1.25, 1.25])  # ‖(400, −300)‖ / 400 = 500 / 400


def test_directional_punishment_is_each_directions_own_difference() -> None:
    p = punishment(np.array([400.0, 0.0]), np.array([0.0, 300.0]), "directional", STEP)
    np.testing.assert_allclose(p, [1.0, 0.75])
    assert punishment(np.ones(2), np.ones(2), "directional", STEP).tolist() == [0.0, 0.0]


def test_sign_flip_swaps_and_negates_and_keeps_the_policy() -> None:
    w = np.array([[[-0.2, -0.5], [0.3, 0.1]], [[-0.4, 0.0], [0.0, 0.0]]])
    flipped = flip_negative(w)
    np.testing.assert_allclose(flipped[0, 0], [0.5, 0.2])  # (θi, θd) → (−θd, −θi)
    np.testing.assert_allclose(flipped[0, 1], [0.3, 0.1])  # nothing negative: unchanged
    np.testing.assert_allclose(flipped[1, 0], [0.0, 0.4])
    assert (flipped >= 0).all()
    np.testing.assert_allclose(flipped[..., 0] - flipped[..., 1], w[..., 0] - w[..., 1])


@pytest.fixture
def arena() -> tuple:
    cfg = arena_defaults().with_overrides({"kernels.count": 200})
    env = Arena2D(cfg.arena)

    def agent(seed: int) -> ReachingAgent:
        return ReachingAgent(seed, 2, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                             cfg.path_limit, env.low, env.high)
    return cfg, env, agent


def _one_coached_step(agent_factory, env, variant: str, coaching: CoachingConfig,
                      learner_weights: np.ndarray | None = None):
    """A teacher whose weights point to +x, a learner with ``learner_weights`` (None: blank):
    one coached step by hand."""
    teacher, learner = agent_factory(1), agent_factory(2)
    w = np.zeros((teacher.kernels.count, 2, 2))
    w[:, 0, 0] = 1.0  # increase x everywhere
    teacher.q.set_learner_weights(0, w)
    if learner_weights is not None:
        learner.q.set_learner_weights(0, learner_weights)
    teacher.limit_config = dataclasses.replace(teacher.limit_config, initial=1, fixed=True)
    teacher.path_limit = 1  # the trial ends after one step
    coached_trial(teacher, learner, env, variant, coaching)
    return learner


def test_eq9_moves_the_virtual_units_toward_minus_p(arena) -> None:
    cfg, env, agent = arena
    learner = _one_coached_step(agent, env, "no_recurrence", CoachingConfig())
    w = learner.weights()
    touched = np.abs(w).sum(axis=(1, 2)) > 0
    assert touched.any()
    mu = cfg.learning.learning_rate
    # Each active kernel's two learning units (one per direction) moved from 0 to μ·(−p): the
    # same −p for both with the euclidean p, and nothing else changed.
    learned = w[touched]
    nonzero = learned[learned != 0]
    assert nonzero.size == 2 * touched.sum()
    assert np.all(nonzero < 0) and np.allclose(nonzero, nonzero[0])
    assert -nonzero[0] / mu <= 2.0 + 1e-9  # p ≤ 2 step lengths (two unit vectors apart)


def test_directional_and_euclidean_differ_and_eq8_at_gamma_zero_is_eq9(arena) -> None:
    _, env, agent = arena
    euclid = _one_coached_step(agent, env, "euclidean",
                               CoachingConfig(coach_rule=CoachRule(discount=0.0))).weights()
    no_rec = _one_coached_step(agent, env, "no_recurrence", CoachingConfig()).weights()
    np.testing.assert_array_equal(euclid, no_rec)  # γ = 0: eq. 8 is eq. 9
    directional = _one_coached_step(agent, env, "directional", CoachingConfig()).weights()
    assert not np.array_equal(directional, no_rec)


def test_recurrence_adds_mu_gamma_q_of_the_next_state(arena) -> None:
    """A learner that has learned something: eq. 8's target −p + γ·Q(s′) differs from eq. 9's
    −p by γ·Q(s′), so each updated unit ends μ·γ·Q(s′) above eq. 9's."""
    cfg, env, agent = arena
    count = cfg.kernels.count
    increase, decrease = 0.6, 0.2  # every kernel the same: Q(s′) of a unit is its column's
    learned = np.zeros((count, 2, 2))
    learned[..., 0], learned[..., 1] = increase, decrease  # the policy steps to +x, +y
    gamma, mu = 0.5, cfg.learning.learning_rate
    euclid = _one_coached_step(agent, env, "euclidean",
                               CoachingConfig(coach_rule=CoachRule(discount=gamma)),
                               learned).weights()
    no_rec = _one_coached_step(agent, env, "no_recurrence", CoachingConfig(), learned).weights()
    updated = no_rec != learned
    assert updated.any()
    assert np.array_equal(euclid != learned, updated)  # the same units learned
    assert not updated[..., 1].any()  # the step went along +x and +y: the increase units
    np.testing.assert_allclose(euclid[updated] - no_rec[updated], mu * gamma * increase,
                               rtol=1e-12)
    np.testing.assert_array_equal(euclid[~updated], no_rec[~updated])


def test_teacher_units_option_punishes_along_the_teachers_step(arena) -> None:
    _, env, agent = arena
    learner = _one_coached_step(agent, env, "no_recurrence",
                                CoachingConfig(coach_rule=CoachRule(punish_units="teacher")))
    w = learner.weights()
    assert (w[:, 0, 0] < 0).any()  # the teacher increased x: that unit was punished
    assert not (w[:, 0, 1] != 0).any()


def test_convergence_trial() -> None:
    assert convergence_trial([True, True, True, False]) == 1
    assert convergence_trial([False, True, True, True]) == 2
    assert convergence_trial([True, False, True, True]) == 5  # no run of three: len + 1
    assert convergence_trial([False] * 20) == 21


def test_a_repeat_is_seeded_and_pairs_its_variants(arena) -> None:
    cfg, _, _ = arena
    cfg = cfg.with_overrides({"protocol.seed": 3})
    coaching = CoachingConfig(teacher_trials=4, coached_trials=2, free_trials=3)
    a = run_repeat(cfg, coaching, 0, ("euclidean", "none"))
    b = run_repeat(cfg, coaching, 0, ("euclidean", "none"))
    assert a == b
    assert len(a["variants"]["euclidean"]["coached"]) == 2
    assert a["variants"]["none"]["coached"] == []
    summary = summarise_coaching([a, b], ("euclidean", "none"), 15.8)
    assert set(summary["euclidean"]) >= {"convergence_trial_median", "converged_within_2",
                                         "success_rate_after_release"}
    for variant in ("euclidean", "none"):  # the summary's rate is the free trials' share
        free = [t["reached"] for repeat in (a, b) for t in repeat["variants"][variant]["free"]]
        assert len(free) == 6
        assert summary[variant]["success_rate_after_release"] == pytest.approx(np.mean(free))


def test_bad_coaching_config_is_refused() -> None:
    with pytest.raises(ConfigError, match="punish_units"):
        CoachingConfig(coach_rule=CoachRule(punish_units="both"))
    with pytest.raises(ConfigError, match="coached_discount"):
        CoachingConfig.from_dict({"coached_discount": 1.0})


def test_coaching_settings_are_flat_as_in_the_result_files() -> None:
    # docs/sweeps/coach_*.json carry this "coaching" section; the rule's discount is
    # coached_discount there (and on the command line: --set coaching.coached_discount=0.9).
    assert CoachingConfig().to_dict() == {
        "teacher_trials": 40, "coached_trials": 20, "free_trials": 20, "coached_discount": 0.5,
        "no_recurrence_p": "euclidean", "punish_units": "virtual", "flip_at_release": True,
        "release_reward": None}
    custom = CoachingConfig.from_dict({"coached_discount": 0.9, "punish_units": "teacher",
                                       "no_recurrence_p": "directional", "free_trials": 3})
    assert custom.coach_rule == CoachRule(discount=0.9, punish_units="teacher",
                                          no_recurrence_p="directional")
    assert custom.free_trials == 3 and custom.teacher_trials == 40
    assert CoachingConfig.from_dict(custom.to_dict()) == custom
    assert custom.rule("euclidean") == CoachRule("euclidean", 0.9, "directional", "teacher")
    with pytest.raises(ConfigError, match=r"unknown setting 'coaching\.discount'"):
        CoachingConfig.from_dict({"discount": 0.9})


def test_release_reward_is_the_learners_structure_only() -> None:
    # The teacher keeps the experiment's reward; the learner's differs only in its structure.
    reward = arena_defaults().reward
    assert CoachingConfig().learner_reward(reward) is reward
    touch = CoachingConfig.from_dict({"release_reward": "A"}).learner_reward(reward)
    assert touch == dataclasses.replace(reward, structure="A")
    assert touch.punishment_max == reward.punishment_max == 35.0
    with pytest.raises(ConfigError, match=r"coaching\.release_reward must be one of A, B"):
        CoachingConfig(release_reward="F")
    with pytest.raises(ConfigError, match=r"coaching\.release_reward"):
        CoachingConfig.from_dict({"release_reward": "touch"})


def test_a_repeat_with_a_release_reward_trains_the_learner_by_it(arena) -> None:
    # Same seeds: the teacher learns the same (the experiment's reward D), the learner does
    # not, and a touch-only learner gets no reward before the touch (D pays approaching steps).
    cfg, _, _ = arena
    cfg = cfg.with_overrides({"protocol.seed": 5})
    coaching = CoachingConfig(teacher_trials=3, coached_trials=2, free_trials=3)
    plain = run_repeat(cfg, coaching, 0, ("directional", "none"))
    touch = run_repeat(cfg, dataclasses.replace(coaching, release_reward="A"), 0,
                       ("directional", "none"))
    assert touch["teacher"] == plain["teacher"]
    assert touch["variants"]["directional"]["coached"] == plain["variants"]["directional"][
        "coached"]  # coached learning is the coach's punishment alone, whatever the reward
    assert touch["variants"] != plain["variants"]


def test_the_nodes_learner_is_the_experiment_default() -> None:
    from reach_rl_ros.config import ActionConfig, LearningConfig
    from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
    from reach_rl_ros.config.presets import FAITHFUL_LEARNER, MEASURED_LEARNER

    node = LearnerNodeConfig()
    assert (node.action.step_length, node.learning.learning_rate,
            node.learning.discount) == (400.0, 0.97, 0.4)
    assert (FAITHFUL_LEARNER.step_length, FAITHFUL_LEARNER.learning_rate,
            FAITHFUL_LEARNER.discount) == (400.0, 0.97, 0.4)
    assert node.action == ActionConfig() and node.learning == LearningConfig()
    assert CoachNodeConfig().step_length == node.action.step_length
    # the earlier nodes' and coaching learner stays a named preset
    assert MEASURED_LEARNER.overrides == {"action.step_length": 250.0,
                                          "learning.learning_rate": 0.9,
                                          "learning.discount": 0.0}

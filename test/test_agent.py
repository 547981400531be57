"""learners.agent: the event-stepped learner equals the batch, persists, and keeps targets."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.config import ActionConfig, ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.batch import LearnerBatch
from reach_rl_ros.learners.records import TrialResult

SMALL = {"kernels.count": 2000, "path_limit.initial": 300}
KEEP = {"path_limit.undo_failed": False}  # failed trials keep their learning: weights non-zero


def _config(env: str, **extra: object) -> ExperimentConfig:
    return ExperimentConfig(env=env).with_overrides({**SMALL, **extra})


def _agent(cfg: ExperimentConfig, seed: object = (3, 1)) -> ReachingAgent:
    return ReachingAgent(seed, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                         cfg.path_limit)


@pytest.mark.parametrize("env_name, extra", [
    ("paper-arm", {}),
    ("paper-arm", {"learning.update_rule": "mean", "action.smooth_with": "intended",
                   "reward.structure": "E", "paper_arm.touch_detection": "swept"}),
    ("armar3", {"armar3.limit_punishment_max": 20.0}),
])
def test_driving_the_agent_reproduces_the_batch_exactly(env_name: str, extra: dict) -> None:
    cfg = _config(env_name, **extra)
    learn = np.array([True] * 5 + [False] * 2 + [True] * 2)
    rec = LearnerBatch(make_env(cfg), [(3, 1)], cfg.kernels, cfg.action, cfg.learning,
                       cfg.reward, cfg.path_limit).run(learn.size, learn=learn)
    agent = _agent(cfg)
    results = run_trials(agent, make_env(cfg), learn.size, learn)
    assert [r.steps for r in results] == rec.steps[0].tolist()
    assert [r.reached for r in results] == rec.reached[0].tolist()
    assert [r.retries for r in results] == rec.retries[0].tolist()
    assert [r.path_limit for r in results] == rec.path_limit[0].tolist()
    np.testing.assert_array_equal([r.returns for r in results], rec.returns[0])
    if env_name == "armar3":
        assert sum(r.retries for r in results) > 0  # the joint limits did come into play


def test_a_c1_agent_with_the_target_radius_reproduces_the_batch() -> None:
    """C1's slope follows the target radius: an agent told the radius learns as the batch
    (which reads it off the environment); one without a radius refuses C1 when it is made,
    and when its reward is set, rather than failing at a step."""
    cfg = _config("paper-arm", **{"reward.structure": "C1"})
    env = make_env(cfg)
    rec = LearnerBatch(env, [(3, 1)], cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                       cfg.path_limit).run(4)
    agent = ReachingAgent((3, 1), 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                          cfg.path_limit, touch_distance=env.radius)
    assert agent.reward.structure == "C"
    assert agent.reward.slope == pytest.approx(1.0 / (3.0 - env.radius))
    assert [r.steps for r in run_trials(agent, make_env(cfg), 4)] == rec.steps[0].tolist()
    with pytest.raises(ValueError, match="C1 needs a target radius"):
        _agent(cfg)
    plain = _agent(_config("paper-arm"))
    with pytest.raises(ValueError, match="C1 needs a target radius"):
        plain.reward = cfg.reward


def test_same_seed_same_run_other_seed_other_run() -> None:
    cfg = _config("paper-arm")
    env = make_env(cfg)
    a = [r.steps for r in run_trials(_agent(cfg, 5), env, 4)]
    b = [r.steps for r in run_trials(_agent(cfg, 5), env, 4)]
    c = [r.steps for r in run_trials(_agent(cfg, 6), env, 4)]
    assert a == b
    assert a != c


def test_trial_result_json_has_the_contract_keys() -> None:
    result = TrialResult(trial=3, phase="train", steps=14, reached=True, path_limit=35,
                         retries=1, returns=2.5)
    data = json.loads(result.to_json())
    assert {"trial", "phase", "steps", "reached", "path_limit", "return"} <= set(data)
    assert data["return"] == 2.5


def test_save_and_load_round_trip_the_weights(tmp_path: Path) -> None:
    cfg = _config("paper-arm", **KEEP)
    env = make_env(cfg)
    agent = _agent(cfg)
    run_trials(agent, env, 3)
    path = tmp_path / "w" / "weights.npz"
    agent.save(path)
    other = _agent(cfg)
    other.load(path)
    np.testing.assert_array_equal(other.weights(), agent.weights())
    assert (other.trial, other.path_limit, other.target) == (agent.trial, agent.path_limit,
                                                             agent.target)
    assert np.abs(agent.weights()).sum() > 0


def test_a_bad_weights_file_is_refused_and_nothing_is_lost(tmp_path: Path) -> None:
    cfg = _config("paper-arm", **KEEP)
    agent = _agent(cfg)
    run_trials(agent, make_env(cfg), 2)
    before = agent.weights()
    assert before.any()
    foreign = _agent(cfg, seed=99)  # another kernel layout
    foreign.save(tmp_path / "foreign.npz")
    with pytest.raises(ValueError, match="layout"):
        agent.load(tmp_path / "foreign.npz")
    bigger = ReachingAgent(0, 4, dataclasses.replace(cfg.kernels, count=2500), cfg.action,
                           cfg.learning, cfg.reward, cfg.path_limit)
    bigger.save(tmp_path / "bigger.npz")
    with pytest.raises(ValueError, match="do not fit"):
        agent.load(tmp_path / "bigger.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a weights file")
    with pytest.raises(ValueError, match="not a reach_rl_ros weights file"):
        agent.load(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="no weights file"):
        agent.load(tmp_path / "missing.npz")
    np.testing.assert_array_equal(agent.weights(), before)


def test_a_new_target_starts_fresh_and_the_old_one_is_kept() -> None:
    cfg = _config("paper-arm", **KEEP)
    env = make_env(cfg)
    agent = _agent(cfg)
    run_trials(agent, env, 3)
    learned, limit = agent.weights(), agent.path_limit
    assert learned.any()
    agent.switch_target("other")
    assert not agent.weights().any()
    assert agent.path_limit == cfg.path_limit.initial
    run_trials(agent, env, 1)
    agent.switch_target("default")
    np.testing.assert_array_equal(agent.weights(), learned)
    assert agent.path_limit == limit
    assert agent.targets == ["default", "other"]


def test_targets_survive_save_and_load(tmp_path: Path) -> None:
    cfg = _config("paper-arm", **KEEP)
    env = make_env(cfg)
    agent = _agent(cfg)
    run_trials(agent, env, 2)
    first = agent.weights()
    assert first.any()
    agent.switch_target("b")
    run_trials(agent, env, 2)
    agent.save(tmp_path / "w.npz")
    other = _agent(cfg)
    other.load(tmp_path / "w.npz")
    assert other.target == "b" and other.targets == ["b", "default"]
    np.testing.assert_array_equal(other.weights(), agent.weights())
    other.switch_target("default")
    np.testing.assert_array_equal(other.weights(), first)


def test_reset_forgets_everything() -> None:
    cfg = _config("paper-arm", **KEEP)
    agent = _agent(cfg)
    run_trials(agent, make_env(cfg), 2)
    agent.switch_target("b")
    agent.reset()
    assert not agent.weights().any()
    assert agent.targets == ["b"] and agent.trial == 0


def test_a_failed_trial_is_undone_when_aborted() -> None:
    cfg = _config("paper-arm")
    env = make_env(cfg)
    agent = _agent(cfg)
    run_trials(agent, env, 2)
    before = agent.weights()
    agent.begin_trial(env.start, float(env.distance(env.start[None])[0]))
    for _ in range(5):
        posture = agent.propose()
        agent.observe(posture, float(env.distance(posture[None])[0]), False)
    assert not np.array_equal(agent.weights(), before)
    result = agent.abort_trial()
    assert result is not None and not result.reached and result.steps == 5
    np.testing.assert_array_equal(agent.weights(), before)


def test_retry_takes_random_steps_then_stays() -> None:
    cfg = _config("paper-arm").with_overrides({"action.max_retries": 3})
    agent = _agent(cfg)
    start = np.full(4, 5000.0)
    agent.begin_trial(start, 1.0)
    agent.propose()
    steps = [agent.retry() for _ in range(4)]
    for s in steps[:3]:
        assert np.linalg.norm(s - start) == pytest.approx(cfg.action.step_length)
    np.testing.assert_array_equal(steps[3], start)  # retries used up: a zero step


def test_misuse_and_bad_input_are_clear_errors() -> None:
    cfg = _config("paper-arm")
    agent = _agent(cfg)
    with pytest.raises(RuntimeError, match="begin_trial"):
        agent.propose()
    agent.begin_trial(np.full(4, 5000.0), 1.0)
    with pytest.raises(RuntimeError, match="propose"):
        agent.observe(np.full(4, 5000.0), 1.0, False)
    agent.propose()
    with pytest.raises(ValueError, match="finite"):
        agent.observe(np.array([1.0, np.nan, 1.0, 1.0]), 1.0, False)
    with pytest.raises(ValueError, match="4 values"):
        agent.observe(np.ones(3), 1.0, False)
    with pytest.raises(ValueError, match="distance"):
        agent.observe(np.full(4, 5000.0), float("nan"), False)


def test_proposals_stay_inside_the_box() -> None:
    cfg = _config("paper-arm").with_overrides({"action.step_length": 2000.0})
    agent = ReachingAgent(0, 4, cfg.kernels, dataclasses.replace(ActionConfig(),
                          step_length=2000.0), cfg.learning, cfg.reward, cfg.path_limit)
    agent.begin_trial(np.array([100.0, 9900.0, 5000.0, 5000.0]), 1.0)
    for _ in range(30):
        p = agent.propose()
        assert np.all((p >= 0) & (p <= 10000))
        agent.observe(p, 1.0, False)


def test_saving_mid_trial_keeps_only_finished_trials(tmp_path: Path) -> None:
    cfg = _config("paper-arm", **KEEP)
    env = make_env(cfg)
    agent = _agent(cfg)
    run_trials(agent, env, 2)
    finished = agent.weights()
    agent.begin_trial(env.start, float(env.distance(env.start[None])[0]))
    for _ in range(5):
        posture = agent.propose()
        agent.observe(posture, float(env.distance(posture[None])[0]), False)
    assert not np.array_equal(agent.weights(), finished)
    agent.save(tmp_path / "mid.npz")
    other = _agent(cfg)
    other.load(tmp_path / "mid.npz")
    np.testing.assert_array_equal(other.weights(), finished)


# -- coached trials (the report's eqs. 8, 9 through the agent) -------------------------------

def _one_kernel(q_weights: np.ndarray | None = None):
    from reach_rl_ros.core.kernels import ActiveSet
    from reach_rl_ros.core.qfield import QField

    q = QField(1, 1, 2)
    if q_weights is not None:
        q.set_learner_weights(0, q_weights)
    one = ActiveSet(rows=np.array([0]), ids=np.array([0]), counts=np.array([1]))
    return q, one


@pytest.mark.parametrize("variant, expected", [
    # teacher (250, 0), virtual (0, -250), step 250: difference (1, 1) step lengths;
    # virtual's units: x increase (col 0), y decrease (col 3); μ = 0.5, Q(s') of those = 0.4
    ("euclidean", {0: 0.5 * (-np.sqrt(2) + 0.5 * 0.4), 3: 0.5 * (-np.sqrt(2) + 0.5 * 0.4)}),
    ("directional", {0: 0.5 * (-1.0 + 0.5 * 0.4), 3: 0.5 * (-1.0 + 0.5 * 0.4)}),
    ("no_recurrence", {0: 0.5 * -np.sqrt(2), 3: 0.5 * -np.sqrt(2)}),
])
def test_coach_update_by_hand(variant: str, expected: dict[int, float]) -> None:
    from reach_rl_ros.config.coaching import CoachRule
    from reach_rl_ros.core.learning import coach_update

    q, one = _one_kernel(np.full((1, 2, 2), 0.4))  # s' = s: one kernel, 0.4 everywhere
    next_active = one
    rule = CoachRule(variant=variant, discount=0.5)
    coach_update(q, one, next_active, np.array([[250.0, 0.0]]), np.array([[0.0, -250.0]]),
                 rule, 250.0, 0.5)
    w = q.learner_weights(0).reshape(-1)
    for column, value in expected.items():
        # θ ← θ + μ(−p + γ·Q(s′) − θ) with θ = Q(s′) = 0.4
        assert w[column] == pytest.approx(0.4 + value - 0.5 * 0.4)
    untouched = [c for c in range(4) if c not in expected]
    assert np.all(w[untouched] == 0.4)


def test_a_coached_trial_executes_the_teachers_step_and_is_never_undone() -> None:
    from reach_rl_ros.config.coaching import CoachRule

    cfg = _config("paper-arm", **{"action.noise_fraction": 0.0})
    agent = _agent(cfg)
    limit = agent.path_limit
    start = np.full(4, 5000.0)
    agent.begin_trial(start, 3.0, phase="coached", coach=CoachRule("directional"),
                      step_limit=3)
    assert agent.coached
    teacher = np.array([250.0, 0.0, 0.0, 0.0])
    c = cfg.action.smoothing
    posture = agent.propose_coached(teacher)
    np.testing.assert_allclose(posture, start + c * teacher)  # smoothed from rest, no noise
    result = None
    state = posture
    for _ in range(3):
        result = agent.observe(state, 3.0, False)
        if result is None:
            state = agent.propose_coached(teacher)
    assert result is not None and result.phase == "coached" and not result.reached
    assert result.steps == 3 and result.path_limit == 3
    assert agent.path_limit == limit  # the learner's own limit is left alone
    w = agent.weights()
    assert np.abs(w).sum() > 0  # failed, but coached learning is kept
    np.testing.assert_array_equal(w, agent.q.committed_weights(0))
    with pytest.raises(RuntimeError, match="coached trial"):
        agent.begin_trial(start, 3.0)
        agent.propose_coached(teacher)
    agent.begin_trial(start, 3.0, coach=CoachRule())
    with pytest.raises(ValueError, match="finite"):
        agent.propose_coached(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="step_limit"):
        agent.begin_trial(start, 3.0, step_limit=0)


def test_leaving_coaching_flips_negative_weights_and_keeps_the_policy() -> None:
    from reach_rl_ros.core.learning import flip_negative

    agent = _agent(_config("paper-arm"))
    rng = np.random.default_rng(0)
    w = rng.normal(size=agent.weights().shape)
    agent.q.set_learner_weights(0, w)
    agent.flip_negative_weights()
    np.testing.assert_array_equal(agent.weights(), flip_negative(w))
    np.testing.assert_allclose(agent.weights()[..., 0] - agent.weights()[..., 1],
                               w[..., 0] - w[..., 1])


def test_released_from_its_coach_the_learner_finishes_the_trial_alone() -> None:
    """release_coach mid-trial: the same trial goes on by the ordinary rule past the coached
    step_limit, the coached learning stays (flipped) when the ordinary rest is undone."""
    from reach_rl_ros.config.coaching import CoachRule
    from reach_rl_ros.core.learning import flip_negative

    cfg = _config("paper-arm", **{"action.noise_fraction": 0.0})
    agent = _agent(cfg)
    limit = agent.path_limit
    start = np.full(4, 5000.0)
    agent.begin_trial(start, 3.0, phase="coached", coach=CoachRule("directional"),
                      step_limit=2)
    state = agent.propose_coached(np.array([250.0, 0.0, 0.0, 0.0]))
    with pytest.raises(RuntimeError, match="between steps"):
        agent.release_coach()
    assert agent.observe(state, 3.0, False) is None
    coached = agent.weights().copy()
    assert np.abs(coached).sum() > 0
    agent.release_coach(flip=True)
    assert agent.in_trial and not agent.coached and agent.steps == 1
    np.testing.assert_array_equal(agent.weights(), flip_negative(coached))
    result = None
    while result is None:  # far beyond the coached step_limit of 2: the path-length limit
        result = agent.observe(agent.propose(), 3.0, False)
    assert result.steps == limit and not result.reached and result.phase == "coached"
    np.testing.assert_array_equal(agent.weights(), flip_negative(coached))  # rest undone
    assert agent.path_limit == limit + cfg.path_limit.failure_increment  # eq. 7, ordinary
    with pytest.raises(RuntimeError, match="coached trial"):
        agent.begin_trial(start, 3.0)
        agent.release_coach()

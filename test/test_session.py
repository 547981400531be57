"""learners.batch: eq. 7, determinism, batch independence, undo, and learning itself."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach_rl_ros.config import (
    ActionConfig,
    ExperimentConfig,
    KernelConfig,
    LearningConfig,
    PaperArmConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.kernels import brute_force_active
from reach_rl_ros.core.learning import next_path_limit
from reach_rl_ros.core.rewards import constraint_punishment, step_reward, unit_rewards
from reach_rl_ros.envs import PaperArm
from reach_rl_ros.learners.batch import LearnerBatch
from reach_rl_ros.learners.records import TrialRecords

# The session tests pin their own configuration (the paper's numbers where it gives them, and
# the values these tests were measured with), so that retuning the package defaults does not
# change what they check. Only the end-to-end learning test uses ExperimentConfig().
ARM = PaperArmConfig(start_deg=(200.0, 200.0, 200.0, 200.0), target=(-0.6, -1.0, -1.2),
                     target_radius=0.42)
ACTION = ActionConfig(step_length=250.0, smoothing=0.6, noise_fraction=0.07)
LEARNING = LearningConfig(learning_rate=0.7, discount=0.7)
REWARD = RewardConfig(structure="D", slope=0.25, punishment_max=35.0)
LIMIT = PathLimitConfig(initial=1000, success_factor=2.5, failure_increment=20)
FAST = PathLimitConfig(initial=300)  # where the limit's size does not matter: shorter failures
RECORD_FIELDS = ("steps", "reached", "path_limit", "returns", "retries", "learned")


def make_batch(seeds, *, kernels=None, action=None, learning=None, reward=None,
               path_limit=None, arm=None) -> LearnerBatch:
    return LearnerBatch(
        PaperArm(arm or ARM), list(seeds), kernels or KernelConfig(count=2000),
        action or ACTION, learning or LEARNING, reward or REWARD, path_limit or LIMIT)


def assert_records_equal(a: TrialRecords, b: TrialRecords, row_a=slice(None),
                         row_b=slice(None)) -> None:
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(a, name)[row_a], getattr(b, name)[row_b],
                                      err_msg=name)


# ------------------------------------------------------------------------------- eq. 7


def test_next_path_limit_eq7_hand_cases():
    cfg = PathLimitConfig()
    assert next_path_limit(1000, True, 40, cfg) == 100
    assert next_path_limit(1000, False, 1000, cfg) == 1020
    assert next_path_limit(100, False, 100, cfg) == 120
    assert next_path_limit(1020, True, 13, cfg) == 33  # 2.5 · 13 = 32.5, rounded up
    assert next_path_limit(33, True, 1, cfg) == 3
    other = PathLimitConfig(initial=50, success_factor=2.0, failure_increment=0)
    assert next_path_limit(50, True, 7, other) == 14
    assert next_path_limit(50, False, 50, other) == 50


def test_records_follow_eq7_and_the_limit():
    batch = make_batch([0, 1, 2, 3])
    rec = batch.run(5)
    assert rec.steps.shape == (4, 5)
    assert np.all(rec.path_limit[:, 0] == 1000)
    for b in range(4):
        for t in range(4):
            assert rec.path_limit[b, t + 1] == next_path_limit(
                int(rec.path_limit[b, t]), bool(rec.reached[b, t]), int(rec.steps[b, t]),
                batch.limit_config)
    assert np.all(rec.steps <= rec.path_limit) and np.all(rec.steps >= 1)
    # A trial that did not reach the target ran exactly to its limit.
    assert np.all(rec.steps[~rec.reached] == rec.path_limit[~rec.reached])
    assert rec.reached.any() and (~rec.reached).any(), "the seeds should show both outcomes"


def test_run_validates_and_handles_zero_trials():
    batch = make_batch([0])
    with pytest.raises(ValueError):
        batch.run(3, learn=np.ones(2, dtype=bool))
    rec = batch.run(0)
    assert rec.steps.shape == (1, 0)
    assert np.all(batch.q.weights == 0.0)


# ---------------------------------------------------------------- determinism/independence


def test_same_seeds_give_identical_records_and_weights():
    a, b = make_batch([3, 4], path_limit=FAST), make_batch([3, 4], path_limit=FAST)
    ra, rb = a.run(4), b.run(4)
    assert_records_equal(ra, rb)
    assert np.array_equal(a.q.weights, b.q.weights)
    # Different seeds do give a different run (so the comparison above can fail).
    rc = make_batch([5, 6], path_limit=FAST).run(4)
    assert not np.array_equal(ra.steps, rc.steps)


def test_a_learner_runs_the_same_alone_or_in_a_batch():
    seeds = [11, 12, 13]
    # Learners move through their trials at different speeds, so with mixed flags some learn
    # while others do not on the same lock-step call.
    learn = np.array([True, False, True, True, False, True])
    together = make_batch(seeds, path_limit=FAST)
    rec = together.run(6, learn=learn, trace_learner=1)
    for i, seed in enumerate(seeds):
        alone = make_batch([seed], path_limit=FAST)
        rec_alone = alone.run(6, learn=learn, trace_learner=0 if i == 1 else None)
        assert_records_equal(rec, rec_alone, row_a=i, row_b=0)
        assert np.array_equal(together.q.learner_weights(i), alone.q.learner_weights(0))
        if i == 1:
            assert rec.paths.keys() == rec_alone.paths.keys() == set(range(6))
            for t in rec.paths:
                assert np.array_equal(rec.paths[t], rec_alone.paths[t])
    assert len(set(rec.steps.sum(axis=1))) == 3, "the learners should not run in step"


def test_a_run_does_not_depend_on_the_cell_size():
    # The index sorts candidates by kernel id, so Q sums run in one order for any grid.
    a = make_batch([21], kernels=KernelConfig(count=2000, cell_size=2000.0), path_limit=FAST)
    b = make_batch([21], kernels=KernelConfig(count=2000, cell_size=3300.0), path_limit=FAST)
    assert_records_equal(a.run(3), b.run(3))
    assert np.array_equal(a.q.weights, b.q.weights)


def test_brute_force_index_gives_the_same_run():
    a = make_batch([22, 23], path_limit=FAST)
    b = make_batch([22, 23], kernels=KernelConfig(count=2000, index="brute_force"),
                   path_limit=FAST)
    assert_records_equal(a.run(3), b.run(3))
    assert np.array_equal(a.q.weights, b.q.weights)


# ----------------------------------------------------------------------- learning and undo


def test_no_weight_changes_with_learning_off():
    batch = make_batch([0, 1], path_limit=FAST)
    rec = batch.run(4, learn=np.zeros(4, dtype=bool))
    assert not rec.learned.any()
    assert np.array_equal(batch.q.weights, np.zeros_like(batch.q.weights))


def test_a_non_learning_trial_keeps_the_weights_of_the_learning_one():
    keep = PathLimitConfig(initial=300, undo_failed=False)  # trial 0 keeps what it wrote
    learned = make_batch([7], path_limit=keep)
    learned.run(1)
    assert np.any(learned.q.weights != 0.0)
    frozen = make_batch([7], path_limit=keep)
    rec = frozen.run(2, learn=np.array([True, False]))
    assert list(rec.learned[0]) == [True, False]
    assert np.array_equal(frozen.q.weights, learned.q.weights)


# The hand starts 3.8 away from this target; one step moves it by less than 0.2.
FAR = PaperArmConfig(start_deg=ARM.start_deg, target=(-1.9, 0.0, 0.0))
ALWAYS_PAID = RewardConfig(structure="B", distance_offset=10.0, punishment_max=35.0)


@pytest.mark.parametrize("undo", [True, False])
def test_failed_trials_are_undone_exactly(undo):
    limit = PathLimitConfig(initial=1, failure_increment=0, undo_failed=undo)
    batch = make_batch([0, 1], arm=FAR, reward=ALWAYS_PAID, path_limit=limit)
    rec = batch.run(5)
    assert not rec.reached.any() and np.all(rec.steps == 1)
    if undo:
        assert np.array_equal(batch.q.weights, np.zeros_like(batch.q.weights))
    else:
        # The control: the same steps without the undo do write weights.
        assert np.count_nonzero(batch.q.weights) > 0


def test_a_failed_trial_after_successes_restores_the_weights_before_it():
    limit = PathLimitConfig(initial=300)
    rec = make_batch(range(6), path_limit=limit).run(5)
    found = [(b, t) for b in range(6) for t in range(1, 5)
             if not rec.reached[b, t] and rec.reached[b, :t].any()]
    assert found, "some seed should fail a trial after a success (several did when written)"
    seed, t = found[0]
    before, through = make_batch([seed], path_limit=limit), make_batch([seed], path_limit=limit)
    before.run(t)
    through.run(t + 1)
    assert np.any(before.q.weights != 0.0)
    assert np.array_equal(before.q.weights, through.q.weights)


# -------------------------------------------- eqs. 1–5 along the traced path, recomputed here


def replay_weights(batch: LearnerBatch, rec: TrialRecords, learner: int) -> np.ndarray:
    """Recompute one learner's weights from its traced postures with eqs. 1, 5 and 7's undo."""
    env, lrn, rew = batch.env, batch.learning, batch.reward
    layout = batch.layouts[learner]
    dims = env.dims
    w = np.zeros((layout.count, 2 * dims))
    start_distance = env.distance(env.start[None])
    for t in sorted(rec.paths):
        path = rec.paths[t]
        assert np.array_equal(path[0], env.start)
        assert len(path) == rec.steps[learner, t] + 1
        saved = w.copy()
        hands = env.hand(path)
        for i in range(len(path) - 1):
            s, s_next = path[i : i + 1], path[i + 1 : i + 2]
            here = np.flatnonzero(brute_force_active(layout, s)[0])
            there = np.flatnonzero(brute_force_active(layout, s_next)[0])
            executed = s_next[0] - s[0]
            cols = 2 * np.arange(dims) + (executed < 0)
            _, d_next, touched = env.measure(s_next, hands[i : i + 1])
            d = env.distance(s)
            assert touched[0] == (rec.reached[learner, t] and i == len(path) - 2)
            r = step_reward(d, d_next, touched, start_distance, rew)
            r_units = unit_rewards(r, constraint_punishment(s_next, env.low, env.high, rew),
                                   rew)[0]
            q_next = w[there][:, cols].mean(axis=0) if there.size else np.zeros(dims)
            if touched[0] and not lrn.bootstrap_at_touch:
                q_next = np.zeros(dims)
            target = r_units + lrn.discount * q_next
            if here.size == 0:
                continue
            block = w[np.ix_(here, cols)]
            base = block.mean(axis=0) if lrn.update_rule == "mean" else block
            w[np.ix_(here, cols)] = block + lrn.learning_rate * (target - base)
        if not rec.reached[learner, t] and batch.limit_config.undo_failed:
            w = saved
    return w


NEAR_BORDER = PaperArmConfig(start_deg=(200.0, 8.0, 200.0, 200.0), target=ARM.target)


@pytest.mark.parametrize(
    ("learning", "reward"),
    [
        (LEARNING, RewardConfig(structure="D", punishment_max=35.0)),
        (dataclasses.replace(LEARNING, update_rule="mean"),
         RewardConfig(structure="D", punishment_max=5.0, punishment_mode="shared")),
        (dataclasses.replace(LEARNING, bootstrap_at_touch=True), RewardConfig(structure="C")),
    ],
    ids=["per_kernel-D-per_angle", "mean-D-shared", "bootstrap-C-retries"],
)
def test_weights_equal_an_independent_replay_of_eq5(learning, reward):
    # Starting near a border (φ1 at 222 units) brings in the constraint punishment and, where
    # it is off, retries. The traced learner is the second of its batch, so its kernel ids are
    # offset; the replay must see both a kept and an undone trial.
    for seed in range(31, 41):
        batch = make_batch([30, seed], kernels=KernelConfig(count=3000), learning=learning,
                           reward=reward, arm=NEAR_BORDER,
                           path_limit=PathLimitConfig(initial=300))
        rec = batch.run(6, trace_learner=1)
        if rec.reached[1].any() and not rec.reached[1].all():
            break
    else:
        pytest.fail("no seed in 31–40 gave both outcomes (most did when written)")
    expected = replay_weights(batch, rec, 1)
    got = batch.q.learner_weights(1).reshape(expected.shape)
    assert np.any(got != 0.0)
    # Not bit for bit: the replay sums means in numpy's own order.
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_first_steps_follow_eqs_2_to_4_without_noise():
    action = ActionConfig(step_length=250.0, noise_fraction=0.0)
    reward = RewardConfig(structure="B", distance_offset=10.0)
    batch = make_batch([41], kernels=KernelConfig(count=10000), action=action, reward=reward,
                       path_limit=PathLimitConfig(initial=3, failure_increment=0,
                                                  undo_failed=False))
    rec = batch.run(3, trace_learner=0)
    assert not rec.reached.any() and np.all(rec.retries == 0)
    for path in rec.paths.values():
        # Every trial starts afresh: eq. 4 with no previous step gives 0.6 · 250.
        assert np.linalg.norm(path[1] - path[0]) == pytest.approx(0.6 * 250.0)
    path = rec.paths[0]
    assert len(path) == 4
    e1, e2 = path[1] - path[0], path[2] - path[1]
    # Step 2: Δ(s1) from the weights written on step 1 (replayed), eq. 3, then eq. 4.
    layout = batch.layouts[0]
    w = np.zeros((layout.count, 8))
    here = np.flatnonzero(brute_force_active(layout, path[0])[0])
    there = np.flatnonzero(brute_force_active(layout, path[1])[0])
    assert np.intersect1d(here, there).size > 0
    env = batch.env
    d0, d1 = env.distance(path[:1]), env.distance(path[1:2])
    r = step_reward(d0, d1, np.array([False]), d0, reward)[0]
    assert r > 0.0
    cols = 2 * np.arange(4) + (e1 < 0)
    w[np.ix_(here, cols)] = LEARNING.learning_rate * r
    q1 = w[there].mean(axis=0)
    delta = q1[0::2] - q1[1::2]
    current = 250.0 * delta / np.linalg.norm(delta)
    np.testing.assert_allclose(e2, 0.6 * current + 0.4 * e1, rtol=1e-9, atol=1e-9)


def test_smoothing_memory_matters_only_with_noise():
    def run(noise, smooth_with):
        action = ActionConfig(step_length=250.0, noise_fraction=noise, smooth_with=smooth_with)
        batch = make_batch([42], action=action, path_limit=PathLimitConfig(initial=150))
        return batch.run(2, trace_learner=0)

    # Without noise (and far from the borders, so without retries) executed = intended, up
    # to the rounding of (s + Δ) − s: the same run to ~1e-12.
    quiet = run(0.0, "executed"), run(0.0, "intended")
    assert np.all(quiet[0].retries == 0)
    np.testing.assert_array_equal(quiet[0].steps, quiet[1].steps)
    np.testing.assert_allclose(quiet[0].returns, quiet[1].returns, rtol=1e-9)
    for t in quiet[0].paths:
        np.testing.assert_allclose(quiet[0].paths[t], quiet[1].paths[t], rtol=1e-9)
    noisy = run(0.07, "executed"), run(0.07, "intended")
    assert not np.array_equal(noisy[0].paths[0], noisy[1].paths[0])


def test_postures_stay_within_the_constraints():
    arm = PaperArmConfig(start_deg=(1.0, 359.0, 1.0, 359.0))
    batch = make_batch([51, 52], arm=arm, path_limit=PathLimitConfig(initial=200))
    rec = batch.run(3, trace_learner=0)
    assert rec.retries[0].sum() > 0, "starting in a corner must trigger retries"
    for path in rec.paths.values():
        assert np.all(path >= 0.0) and np.all(path <= 10000.0)


# ------------------------------------------------------------------------- it does learn


@pytest.mark.slow
def test_the_default_paper_arm_learns_to_reach():
    # The package's default experiment (paper arm, 10000 kernels, reward D with punishment 35,
    # step 400, μ 1; the shortest path is 6.7 steps). Measured on 2026-12-13, seeds 0–3: the
    # last 10 of 40 trials all reach the target, in 13.9 steps on average (six groups of four
    # seeds: 9.0–13.9 steps, 93–100 % reached). The same learners frozen at zero weights walk
    # at random: 8 of their 40 trials reach the target, and the mean trial takes 366 steps.
    cfg = ExperimentConfig()

    def batch() -> LearnerBatch:
        return LearnerBatch(PaperArm(cfg.paper_arm), [0, 1, 2, 3], cfg.kernels, cfg.action,
                            cfg.learning, cfg.reward, cfg.path_limit)

    rec = batch().run(40)
    last = rec.steps[:, -10:].mean()
    assert rec.reached[:, -10:].mean() >= 0.8
    assert last < 3 * 6.7, last
    frozen = batch().run(10, learn=np.zeros(10, dtype=bool))
    assert frozen.reached.mean() < 0.6
    assert frozen.steps.mean() > 5 * last, (frozen.steps.mean(), last)

"""reach_rl_ros.core.qfield: eq. 1 (mean over active kernels), eq. 5 and the undo journal."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.core.kernels import ActiveSet
from reach_rl_ros.core.qfield import DECREASE, INCREASE, QField


def active_set(rows_ids: list[list[int]]) -> ActiveSet:
    """An ActiveSet from one list of (global) kernel ids per state row."""
    rows = np.concatenate([np.full(len(ids), r, dtype=np.int64)
                           for r, ids in enumerate(rows_ids)] + [np.zeros(0, np.int64)])
    ids = np.concatenate([np.asarray(ids, dtype=np.int64) for ids in rows_ids]
                         + [np.zeros(0, np.int64)])
    counts = np.array([len(ids) for ids in rows_ids], dtype=np.int64)
    return ActiveSet(rows=rows, ids=ids, counts=counts)


# weights[k, j, a]: kernel k, angle j, a = increase/decrease
HAND = np.array([
    [[1.0, 2.0], [3.0, 4.0]],
    [[10.0, 20.0], [30.0, 40.0]],
    [[-1.0, 0.5], [0.0, 8.0]],
])


def hand_field() -> QField:
    q = QField(n_learners=1, n_kernels=3, dims=2)
    q.set_learner_weights(0, HAND)
    return q


def test_column_layout_constants():
    assert (INCREASE, DECREASE) == (0, 1)
    q = hand_field()
    # Column 2j is "increase angle j", 2j + 1 "decrease angle j".
    np.testing.assert_array_equal(q.weights[1], [10.0, 20.0, 30.0, 40.0])


def test_eq1_mean_over_active_kernels_hand_case():
    q = hand_field()
    values = q.q_values(active_set([[0, 2], [1], []]))
    assert values.shape == (3, 2, 2)
    # Kernels 0 and 2 active: Q = (θ⁰ + θ²) / 2.
    np.testing.assert_array_equal(values[0], [[0.0, 1.25], [1.5, 6.0]])
    np.testing.assert_array_equal(values[1], HAND[1])
    # No active kernel: Q = 0 (the action rule then explores).
    np.testing.assert_array_equal(values[2], np.zeros((2, 2)))


def test_eq1_random_batch_equals_direct_mean_and_is_row_independent():
    rng = np.random.default_rng(0)
    q = QField(n_learners=3, n_kernels=50, dims=4)
    for b in range(3):
        q.set_learner_weights(b, rng.normal(size=(50, 4, 2)))
    rows_ids = [sorted(rng.choice(50, size=rng.integers(0, 12), replace=False) + 50 * b)
                for b in (2, 0, 1, 0, 2)]
    values = q.q_values(active_set(rows_ids))
    for r, ids in enumerate(rows_ids):
        expected = q.weights[ids].mean(axis=0) if ids else np.zeros(8)
        np.testing.assert_allclose(values[r].reshape(-1), expected, rtol=1e-12, atol=1e-15)
        # Bit for bit the same value whether the row is evaluated alone or in the batch.
        alone = q.q_values(active_set([ids]))[0]
        np.testing.assert_array_equal(values[r], alone)


def test_eq5_per_kernel_hand_numbers():
    q = hand_field()
    active = active_set([[0, 2]])
    columns = np.array([[0, 3]])  # increase angle 0, decrease angle 1
    targets = np.array([[1.0, -0.5]])
    q.update(active, columns, targets, learning_rate=0.5)
    # θ ← θ + μ (r + γQ(s′) − θ) for each active kernel, on its own weight:
    # kernel 0: col 0: 1 + .5(1 − 1) = 1;       col 3: 4 + .5(−.5 − 4) = 1.75
    # kernel 2: col 0: −1 + .5(1 + 1) = 0;      col 3: 8 + .5(−.5 − 8) = 3.75
    expected = HAND.reshape(3, 4).copy()
    expected[0, 0], expected[0, 3] = 1.0, 1.75
    expected[2, 0], expected[2, 3] = 0.0, 3.75
    np.testing.assert_array_equal(q.weights, expected)


def test_eq5_mean_rule_hand_numbers():
    q = hand_field()
    active = active_set([[0, 2]])
    columns = np.array([[1, 2]])  # decrease angle 0, increase angle 1
    targets = np.array([[2.0, 4.0]])
    before = q.q_values(active)
    reference = np.array([[before[0, 0, 1], before[0, 1, 0]]])
    np.testing.assert_array_equal(reference, [[1.25, 1.5]])
    q.update(active, columns, targets, learning_rate=0.4, reference=reference)
    # Every active kernel moves by μ (target − Q(s)): col 1 by .4(2 − 1.25) = .3,
    # col 2 by .4(4 − 1.5) = 1.
    expected = HAND.reshape(3, 4).copy()
    expected[[0, 2], 1] += 0.4 * (2.0 - 1.25)
    expected[[0, 2], 2] += 0.4 * (4.0 - 1.5)
    np.testing.assert_allclose(q.weights, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(q.weights[[0, 2], 1], [2.3, 0.8])
    np.testing.assert_allclose(q.weights[[0, 2], 2], [4.0, 1.0])


def test_update_touches_only_chosen_columns_and_active_kernels():
    rng = np.random.default_rng(1)
    q = QField(n_learners=2, n_kernels=20, dims=4)
    for b in range(2):
        q.set_learner_weights(b, rng.normal(size=(20, 4, 2)))
    before = q.weights.copy()
    active = active_set([[3, 7, 11], [20, 25]])
    columns = np.array([[0, 3, 4, 7], [1, 2, 5, 6]])
    q.update(active, columns, rng.normal(size=(2, 4)), learning_rate=0.7)
    changed = q.weights != before
    expected = np.zeros_like(changed)
    for r, ids in enumerate([[3, 7, 11], [20, 25]]):
        for k in ids:
            expected[k, columns[r]] = True
    np.testing.assert_array_equal(changed, expected)


def test_rows_learning_masks_a_row():
    q = QField(n_learners=2, n_kernels=4, dims=2)
    active = active_set([[0, 1], [4, 6]])
    q.update(active, np.array([[0, 2], [0, 2]]), np.ones((2, 2)), 0.5,
             rows_learning=np.array([False, True]))
    assert np.all(q.weights[:4] == 0.0)
    np.testing.assert_array_equal(q.weights[[4, 6]][:, [0, 2]], np.full((2, 2), 0.5))
    assert np.all(q.weights[[5, 7]] == 0.0)


def _random_updates(q: QField, rng: np.random.Generator, learners: list[int], n: int) -> None:
    """n eq. 5 updates, each touching overlapping kernels of every listed learner."""
    for _ in range(n):
        rows_ids = [sorted(rng.choice(8, size=4, replace=False) + q.n_kernels * b)
                    for b in learners]
        columns = 2 * np.arange(q.dims) + rng.integers(0, 2, size=(len(learners), q.dims))
        q.update(active_set(rows_ids), columns, rng.normal(size=(len(learners), q.dims)),
                 learning_rate=0.3, reference=None if rng.random() < 0.5
                 else rng.normal(size=(len(learners), q.dims)))


def test_rollback_restores_bit_for_bit_and_only_that_learner():
    rng = np.random.default_rng(2)
    q = QField(n_learners=3, n_kernels=8, dims=4)
    for b in range(3):
        q.set_learner_weights(b, rng.normal(size=(8, 4, 2)) / 3.0)
    start = q.weights.copy()
    _random_updates(q, rng, [0, 1, 2], n=6)  # same rows written several times
    after = q.weights.copy()
    assert not np.array_equal(after[:8], start[:8])
    restored = q.rollback(0)
    assert restored == int(np.any(after[:8] != start[:8], axis=1).sum())
    assert np.array_equal(q.weights[:8], start[:8])
    assert np.array_equal(q.weights[8:], after[8:]), "other learners must keep their writes"
    assert q.rollback(0) == 0
    q.rollback(2)
    assert np.array_equal(q.weights[16:], start[16:])
    assert np.array_equal(q.weights[8:16], after[8:16])


def test_rollback_from_zero_weights_returns_to_zeros():
    rng = np.random.default_rng(3)
    q = QField(n_learners=1, n_kernels=8, dims=2)
    _random_updates(q, rng, [0], n=4)
    assert np.any(q.weights != 0.0)
    q.rollback(0)
    assert np.array_equal(q.weights, np.zeros_like(q.weights))


def test_commit_then_rollback_restores_nothing():
    rng = np.random.default_rng(4)
    q = QField(n_learners=2, n_kernels=8, dims=4)
    _random_updates(q, rng, [0, 1], n=3)
    q.commit(0)
    committed = q.weights.copy()
    assert q.rollback(0) == 0
    assert np.array_equal(q.weights, committed)
    # Later writes are undone back to the commit point, not to the start.
    _random_updates(q, rng, [0], n=3)
    assert not np.array_equal(q.weights[:8], committed[:8])
    q.rollback(0)
    assert np.array_equal(q.weights[:8], committed[:8])
    # Learner 1 never committed: its rollback goes back to zeros.
    q.rollback(1)
    assert np.array_equal(q.weights[8:], np.zeros((8, 8)))


def test_learner_weights_is_a_copy_and_set_validates():
    q = hand_field()
    w = q.learner_weights(0)
    np.testing.assert_array_equal(w, HAND)
    w[0, 0, 0] = 99.0
    assert q.weights[0, 0] == 1.0
    with pytest.raises(ValueError):
        q.set_learner_weights(0, np.zeros((3, 2, 3)))
    with pytest.raises(ValueError):
        q.set_learner_weights(0, np.full((3, 2, 2), np.nan))


def test_learner_journal_views_one_learners_rows_in_place():
    rng = np.random.default_rng(5)
    q = QField(n_learners=3, n_kernels=8, dims=4)
    _random_updates(q, rng, [0, 1, 2], n=3)
    journal = q.learner_journal(1)
    assert journal.weights.shape == journal.backup.shape == (8, 8)
    assert journal.dirty.shape == (8,) and journal.dirty.any()
    assert np.shares_memory(journal.weights, q.weights)
    np.testing.assert_array_equal(journal.weights, q.weights[8:16])
    # What rollback restores is exactly the dirty rows' backups.
    expected = journal.weights.copy()
    expected[journal.dirty] = journal.backup[journal.dirty]
    np.testing.assert_array_equal(q.committed_weights(1).reshape(8, 8), expected)
    q.rollback(1)
    np.testing.assert_array_equal(q.weights[8:16], expected)
    assert not journal.dirty.any(), "the views follow the field"
    with pytest.raises(IndexError):
        q.learner_journal(3)


def test_rollback_keeping_decreases_restores_only_the_raised_weights():
    rng = np.random.default_rng(5)
    q = QField(n_learners=2, n_kernels=8, dims=4)
    for b in range(2):
        q.set_learner_weights(b, rng.normal(size=(8, 4, 2)) / 3.0)
    start = q.weights.copy()
    _random_updates(q, rng, [0, 1], n=6)
    after = q.weights.copy()
    lowered = after[:8] < start[:8]
    assert lowered.any() and (after[:8] > start[:8]).any()
    q.rollback(0, keep_decreases=True)
    assert np.array_equal(q.weights[:8][lowered], after[:8][lowered])
    assert np.array_equal(q.weights[:8][~lowered], start[:8][~lowered])
    assert np.array_equal(q.weights[8:], after[8:]), "other learners must keep their writes"
    assert q.rollback(0) == 0, "the rollback clears the journal as the full one does"


def test_a_port_keeping_the_journal_invariant_matches_update_commit_and_rollback():
    """Writing through learner_journal as the invariant says leaves the field as update and
    rollback/commit do (what the compiled engine relies on)."""
    rng = np.random.default_rng(6)
    ours, port = QField(2, 8, 4), QField(2, 8, 4)
    for b in range(2):
        w = rng.normal(size=(8, 4, 2))
        ours.set_learner_weights(b, w)
        port.set_learner_weights(b, w)
    for undo in (True, False, True):
        for _ in range(4):
            kernels = np.sort(rng.choice(8, size=3, replace=False))
            columns = 2 * np.arange(4) + rng.integers(0, 2, size=(1, 4))
            targets = rng.normal(size=(1, 4))
            ours.update(active_set([list(8 + kernels)]), columns, targets, 0.3)
            j = port.learner_journal(1)
            for k in kernels:
                if not j.dirty[k]:
                    j.backup[k] = j.weights[k]
                    j.dirty[k] = True
                cols = columns[0]
                j.weights[k, cols] = j.weights[k, cols] + 0.3 * (targets[0] - j.weights[k, cols])
        assert np.array_equal(ours.weights, port.weights)
        if undo:
            ours.rollback(1)
            j.weights[j.dirty] = j.backup[j.dirty]
        else:
            ours.commit(1)
        j.dirty[:] = False
        assert np.array_equal(ours.weights, port.weights)

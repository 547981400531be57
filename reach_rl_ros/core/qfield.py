"""The Q field of eq. 1 with the eq. 5 update and an exact undo journal.

Weights θᵏ_j(a) are stored per global kernel id (see :class:`~reach_rl_ros.core.kernels.GridIndex`)
as a row of ``2·dims`` numbers: column ``2j`` is "increase angle j", ``2j + 1`` "decrease".

The journal keeps, for every row written since a learner's trial began, its value before the
first write; undoing a failed trial copies those rows back, so weights return bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from reach_rl_ros.core.kernels import ActiveSet

INCREASE, DECREASE = 0, 1


class LearnerJournal(NamedTuple):
    """One learner's weights and undo journal, as writable views into a :class:`QField`.

    Row k of each array is the learner's kernel k. The journal's invariant: wherever
    ``dirty[k]`` is true, ``backup[k]`` holds row k as it was at the learner's last commit or
    rollback (before its first write since); where it is false, ``backup[k]`` means nothing and
    ``weights[k]`` is unchanged since then. Whoever writes a row must keep it: copy the row to
    ``backup`` and set ``dirty`` before its first write, and at the end of a learning trial
    either clear ``dirty`` (commit) or copy the dirty rows back first (rollback).
    """

    weights: np.ndarray
    """(kernels, 2·dims) float: the learner's weights θ, columns as in :class:`QField`."""
    backup: np.ndarray
    """(kernels, 2·dims) float: each dirty row's value before its first write in the trial."""
    dirty: np.ndarray
    """(kernels,) bool: the rows written since the last commit or rollback."""


class QField:
    """Weights and Q values for a batch of learners sharing one id space."""

    def __init__(self, n_learners: int, n_kernels: int, dims: int) -> None:
        self.n_learners = n_learners
        self.n_kernels = n_kernels
        self.dims = dims
        rows = n_learners * n_kernels
        self.weights = np.zeros((rows, 2 * dims))
        self._backup = np.zeros_like(self.weights)
        self._dirty = np.zeros(rows, dtype=bool)

    def q_values(self, active: ActiveSet) -> np.ndarray:
        """Eq. 1: the mean weight over active kernels, Q (n, dims, 2); 0 where none is active."""
        return self.q_values_flat(active).reshape(active.counts.size, self.dims, 2)

    def q_values_flat(self, active: ActiveSet) -> np.ndarray:
        """Q as (n, 2·dims): column 2j = increase, 2j + 1 = decrease of angle j."""
        counts = active.counts
        n = counts.size
        if not active.ids.size:
            return np.zeros((n, 2 * self.dims))
        # Per-row segment sums: a row's value never depends on the other rows of the batch.
        gathered = self.weights.take(active.ids, axis=0)
        starts = np.cumsum(counts) - counts
        if counts.min() > 0:  # the usual case: every row has kernels, no masking needed
            return np.add.reduceat(gathered, starts) / counts[:, None]
        sums = np.zeros((n, 2 * self.dims))
        nonempty = counts > 0
        sums[nonempty] = np.add.reduceat(gathered, starts[nonempty])
        return sums / np.maximum(counts, 1)[:, None]

    def update(self, active: ActiveSet, columns: np.ndarray, targets: np.ndarray,
               learning_rate: float, reference: np.ndarray | None = None,
               rows_learning: np.ndarray | None = None) -> None:
        """Eq. 5 for the kernels active in s: θ ← θ + μ(target − θ) on the chosen columns.

        ``columns`` (n, dims) names the unit learning along each angle (2j or 2j + 1),
        ``targets`` (n, dims) holds r + γ·Q(s′). With ``reference`` (n, dims) the error is taken
        against it (the mean Q(s)) instead of each kernel's own weight. ``rows_learning`` (n,)
        masks rows that do not learn on this step.
        """
        rows, kernel_ids = active.rows, active.ids
        if rows_learning is not None:
            keep = rows_learning[rows]
            rows, kernel_ids = rows[keep], kernel_ids[keep]
        if rows.size == 0:
            return
        self._journal(kernel_ids)
        # Flat positions into the weights: one take/put instead of 2-D fancy indexing.
        flat = self.weights.reshape(-1)
        at = kernel_ids[:, None] * (2 * self.dims) + columns.take(rows, axis=0)
        old = flat.take(at)
        base = old if reference is None else reference.take(rows, axis=0)
        flat[at] = old + learning_rate * (targets.take(rows, axis=0) - base)

    def _journal(self, kernel_ids: np.ndarray) -> None:
        fresh = kernel_ids[~self._dirty[kernel_ids]]
        self._backup[fresh] = self.weights[fresh]
        self._dirty[fresh] = True

    def _range(self, learner: int) -> slice:
        return slice(learner * self.n_kernels, (learner + 1) * self.n_kernels)

    def learner_journal(self, learner: int) -> LearnerJournal:
        """Views (no copies) of one learner's weights, backup rows and dirty flags.

        This is the door for an engine port (such as the compiled trial loop) that runs a
        learner's eq. 5 updates, commits and rollbacks itself instead of through
        :meth:`update`, :meth:`commit` and :meth:`rollback`: it writes these arrays in place,
        keeping the journal's invariant (see :class:`LearnerJournal`), so the field is left
        exactly as those methods would leave it. Reading them is also how to compare two
        fields' journals. The numpy loop does not use this; its hot paths stay as they are.
        """
        if not 0 <= learner < self.n_learners:
            raise IndexError(f"learner {learner} out of range 0..{self.n_learners - 1}")
        span = self._range(learner)
        return LearnerJournal(self.weights[span], self._backup[span], self._dirty[span])

    def commit(self, learner: int) -> None:
        """Keep what this learner learned in its trial."""
        self._dirty[self._range(learner)] = False

    def rollback(self, learner: int, keep_decreases: bool = False) -> int:
        """Undo every write of this learner since its last commit; returns rows restored.

        With ``keep_decreases`` a weight the trial lowered keeps its new value and only the
        raised ones are restored (``path_limit.undo_keeps_decreases``, ours)."""
        span = self._range(learner)
        rows = np.flatnonzero(self._dirty[span]) + span.start
        self.weights[rows] = (np.minimum(self.weights[rows], self._backup[rows])
                              if keep_decreases else self._backup[rows])
        self._dirty[rows] = False
        return int(rows.size)

    def learner_weights(self, learner: int) -> np.ndarray:
        """A copy of one learner's weights as (kernels, dims, 2)."""
        return self.weights[self._range(learner)].reshape(self.n_kernels, self.dims, 2).copy()

    def committed_weights(self, learner: int) -> np.ndarray:
        """Like :meth:`learner_weights`, without the running trial's uncommitted changes
        (what a rollback would leave): what is safe to save in the middle of a trial."""
        span = self._range(learner)
        weights = self.weights[span].copy()
        dirty = self._dirty[span]
        weights[dirty] = self._backup[span][dirty]
        return weights.reshape(self.n_kernels, self.dims, 2)

    def set_learner_weights(self, learner: int, weights: np.ndarray) -> None:
        expected = (self.n_kernels, self.dims, 2)
        weights = np.asarray(weights, dtype=float)
        if weights.shape != expected:
            raise ValueError(f"weights must have shape {expected}, got {weights.shape}")
        if not np.all(np.isfinite(weights)):
            raise ValueError("weights must be finite")
        self.weights[self._range(learner)] = weights.reshape(self.n_kernels, 2 * self.dims)
        self._dirty[self._range(learner)] = False

"""An optional compiled engine for :meth:`~reach_rl_ros.learners.batch.LearnerBatch.run` (numba):
a declared port of the numpy trial loop.

Why it exists: the numpy loop costs ≈ 0.3 ms per lock-step iteration (several dozen numpy calls
on arrays of a few elements), and a condition takes as many iterations as its slowest learner
has steps. Compiled, a step costs a few microseconds, and learners simply run one after the
other: they share nothing (own kernels, weights, random stream), so the order cannot change a
result.

It is the same method, operation for operation: the same random vectors in the same order,
the same float arithmetic in the same order (numpy's pairwise sums for Q, einsum's two-lane
sums for norms), and the same ascending-id order of the active kernels; a test checks that
records, weights, journals and random streams are bit-identical to the numpy engine on many
configurations. Only this module imports numba; the core itself stays numpy-only, and
``engine: auto`` falls back to numpy without it.

What it ports (every name below is in ``reach_rl_ros``; a change there must be mirrored here):

=============================  ===============================================================
compiled function / block      the function it ports
=============================  ===============================================================
``_q_values``                  ``core.qfield.QField.q_values_flat`` (eq. 1)
``_active``, ``_fill_cell``    ``core.kernels.GridIndex.active`` /
                               ``core.kernels.BruteForceIndex.active`` (binary kernels)
``_draw``                      ``core.actions.NormalStreams.draw`` / ``draw_pair``
eqs. 2-4 block                 ``core.actions.normalised_steps``, ``core.actions.smooth``,
                               ``core.actions.motor_noise``
retry block                    ``core.actions.retry_inside``
``_hand``                      ``envs.paper_arm.PaperArm.hand``
``_touches``                   ``envs.paper_arm.segment_touches_sphere``
``_step_reward``               ``core.rewards.step_reward``
punishment block               ``core.rewards.constraint_punishment``,
                               ``core.rewards.unit_rewards``
``_eq5``                       ``core.qfield.QField.update`` (eq. 5, with its journal)
end of a trial                 ``core.qfield.QField.commit`` / ``core.qfield.QField.rollback``,
                               then ``core.learning.next_path_limit`` (eq. 7)
``_run_learner``               ``learners.batch.LearnerBatch.run`` for one learner
``LayoutIndex`` (``_lookup``)  ``core.kernels.GridIndex.active``, by ``_active``
``LayoutQField`` (``_q_rows``, ``core.qfield.QField.q_values_flat`` / ``update``, by
``_update_rows``)              ``_q_values`` / ``_eq5``
=============================  ===============================================================

The port touches no private state of other classes. It reads the batch through
:class:`~reach_rl_ros.learners.engine.EngineBatch` and works in place on the two doors the core
opens for it: :meth:`~reach_rl_ros.core.qfield.QField.learner_journal` (a learner's weights,
backup rows and dirty flags, kept to the journal's invariant) and
:meth:`~reach_rl_ros.core.actions.NormalStreams.learner_stream` with
:meth:`~reach_rl_ros.core.actions.NormalStreams.set_position` (a learner's Generator, buffer and
read position), so the batch is left exactly as the numpy loop leaves it.

Supported: the paper arm, binary kernels (grid or brute-force index: the same sets), every
reward, punishment, action, learning and path-limit option. Not supported (numpy runs them):
ARMAR-III and the 2-D arena, gaussian kernels, and traced runs.

A :class:`~reach_rl_ros.learners.agent.ReachingAgent` steps in Python against any environment
(ARMAR-III, a robot, a target field's slice) and calls only its index and Q field; with
``engine`` "compiled" (or "auto") those are :class:`LayoutIndex` and :class:`LayoutQField`,
which run the loop's own ``_active``, ``_q_values`` and ``_eq5`` on the agent's given layout
(one learner, binary kernels, 4-D, centres inside the cube): the same active sets, Q values and
writes as GridIndex and QField, bit for bit (tested on the paper arm, ARMAR-III and slices).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from reach_rl_ros.config import REWARD_STRUCTURES, KernelConfig
from reach_rl_ros.core.actions import mean_normal_norm
from reach_rl_ros.core.kernels import ActiveSet, KernelLayout
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.envs.paper_arm import RAD_PER_UNIT, PaperArm
from reach_rl_ros.learners.engine import EngineBatch
from reach_rl_ros.learners.records import TrialRecords

if tuple(int(part) for part in numba.__version__.split(".")[:2]) < (0, 68):
    # The oldest numba this engine was checked against (bit-identical on numpy 2.4 and 1.26);
    # with an older one, engine "auto" runs numpy instead.
    raise ImportError(f"the compiled engine needs numba >= 0.68, found {numba.__version__}")

_CELLS_PER_AXIS = 10
"""The engine's own grid over each learner's kernel centres (10⁴ cells for 4-D)."""


class _Arm(NamedTuple):
    rad_per_unit: float
    upper: float
    fore: float
    target: np.ndarray
    radius2: float
    swept: bool


class _Action(NamedTuple):
    step_length: float
    smoothing: float
    keep_previous: float
    noise_fraction: float
    per_component: bool
    mean_norm: float
    smooth_executed: bool
    max_retries: int


class _Learning(NamedTuple):
    learning_rate: float
    discount: float
    mean_rule: bool
    bootstrap_at_touch: bool


class _Reward(NamedTuple):
    structure: int
    slope: float
    offset: float
    touch_reward: float
    touch_bonus: bool
    constant_reward: float
    away_threshold: float
    gain: float
    punishment_max: float
    zone: np.ndarray
    shared: bool


class _Limit(NamedTuple):
    initial: int
    success_factor: float
    failure_increment: int
    undo_failed: bool
    undo_keeps_decreases: bool
    fixed: bool


def unsupported(batch: EngineBatch, trace_learner: int | None) -> str | None:
    """Why this engine cannot run the batch (None when it can)."""
    if not isinstance(batch.env, PaperArm):
        return f"the compiled engine runs the paper arm only, not {type(batch.env).__name__}"
    if batch.kernels_config.activation != "binary":
        return "the compiled engine runs binary kernels only"
    if trace_learner is not None:
        return "the compiled engine does not trace paths"
    return None


def run(batch: EngineBatch, trials: int, learn: np.ndarray, rec: TrialRecords) -> None:
    """Fill ``rec`` as the numpy loop would, leaving weights, journal and streams as it does."""
    env, q_field, streams = batch.env, batch.q, batch.streams
    act, lrn, rew, lim = batch.action, batch.learning, batch.reward, batch.limit_config
    low = np.asarray(env.low, dtype=float)
    high = np.asarray(env.high, dtype=float)
    arm = _Arm(float(RAD_PER_UNIT), float(env.lengths[0]), float(env.lengths[1]),
               np.asarray(env.target, dtype=float), float(env.radius**2),
               env.config.touch_detection == "swept")
    action = _Action(float(act.step_length), float(act.smoothing), float(1.0 - act.smoothing),
                     float(act.noise_fraction), act.noise_model == "per_component",
                     float(mean_normal_norm(batch.dims)), act.smooth_with == "executed",
                     int(act.max_retries))
    learning = _Learning(float(lrn.learning_rate), float(lrn.discount),
                         lrn.update_rule == "mean", bool(lrn.bootstrap_at_touch))
    reward = _Reward(REWARD_STRUCTURES.index(rew.structure), float(rew.slope),
                     float(rew.distance_offset), float(rew.touch_reward), bool(rew.touch_bonus),
                     float(rew.constant_reward), float(rew.away_threshold),
                     float(rew.differential_gain), float(rew.punishment_max),
                     rew.punishment_zone * (high - low), rew.punishment_mode == "shared")
    limit = _Limit(int(lim.initial), float(lim.success_factor), int(lim.failure_increment),
                   bool(lim.undo_failed), bool(lim.undo_keeps_decreases), bool(lim.fixed))
    start = np.asarray(env.start, dtype=float)
    start_hand, start_distance, _ = env.measure(start[None, :], env.hand(start[None, :]))
    learn = np.ascontiguousarray(learn, dtype=np.bool_)
    for b in range(batch.n):
        layout = batch.layouts[b]
        journal = q_field.learner_journal(b)
        # The learner's buffer and Generator are used in place: numba's Generator draws the
        # same numbers as numpy's and advances the same state.
        stream = streams.learner_stream(b)
        position = _run_learner(
            trials, learn, layout.centers, layout.radii**2,
            journal.weights, journal.backup, journal.dirty,
            stream.generator, stream.buffer, stream.position,
            start, start_hand[0], float(start_distance[0]), low, high,
            arm, action, learning, reward, limit,
            rec.steps[b], rec.reached[b], rec.path_limit[b], rec.returns[b], rec.retries[b])
        streams.set_position(b, position)


# -- a given layout: the index and Q field of one agent ------------------------------------------
# The trial loop above needs the whole run in numba; a ReachingAgent (a target field's slice,
# ARMAR-III, a robot) steps in Python and calls only the index and the Q field. These two
# serve it with the loop's own functions (_active, _q_values, _eq5), so each rule has one
# compiled copy, and give what GridIndex and QField give, bit for bit.

LAYOUT_DIMS = 4
"""The compiled active set is written for 4-D postures (the arms' four angles)."""


def layout_unsupported(layouts: list[KernelLayout], config: KernelConfig) -> str | None:
    """Why :class:`LayoutIndex` cannot serve these layouts (None when it can)."""
    if config.activation != "binary":
        return "the compiled index serves binary kernels only"
    if len(layouts) != 1:
        return f"the compiled index serves one learner, not {len(layouts)}"
    layout = layouts[0]
    if layout.dims != LAYOUT_DIMS:
        return f"the compiled index serves {LAYOUT_DIMS}-D layouts, not {layout.dims}-D"
    # A state outside the grid is clamped to a border cell; that cell's candidates hold every
    # kernel active there only if the centres are inside the grid's cube.
    if layout.count and not (np.all(layout.centers >= 0.0)
                             and np.all(layout.centers <= config.space_size)):
        return "the compiled index needs kernel centres inside [0, kernels.space_size]"
    return None


class LayoutIndex:
    """GridIndex.active for one learner's given layout, by the trial loop's ``_active``:
    the same kernels in the same ascending order (the grid differs: its own 10 cells per
    axis; a cell's candidates are filled on its first visit, as GridIndex's)."""

    def __init__(self, layouts: list[KernelLayout], config: KernelConfig) -> None:
        reason = layout_unsupported(layouts, config)
        if reason is not None:
            raise ValueError(reason)
        layout = layouts[0]
        self.dims = layout.dims
        self.count = layout.count
        self.n_learners = 1
        self.centers = np.ascontiguousarray(layout.centers, dtype=float)
        self.radii2 = np.ascontiguousarray(layout.radii**2, dtype=float)
        cells = _CELLS_PER_AXIS
        self.h = float(config.space_size) / cells
        self.cells = cells
        self.reach = int(np.floor(np.sqrt(self.radii2.max()) / self.h)) + 1
        self.starts, self.members = _bucket_centres(self.centers, self.h, cells)
        self.cell_start = np.full(cells**LAYOUT_DIMS, -1, dtype=np.int64)
        self.cell_count = np.zeros(cells**LAYOUT_DIMS, dtype=np.int64)
        self.pool = np.empty(1 << 16, dtype=np.int64)
        self.used = np.zeros(1, dtype=np.int64)
        self.scratch = np.empty(self.count, dtype=np.int64)
        self.found = np.empty(self.count, dtype=np.int64)
        self.zero_rows = np.zeros(self.count, dtype=np.int64)
        """Every active set's rows (all 0), shared read-only."""
        self.zero_rows.flags.writeable = False

    def active(self, learners: np.ndarray, states: np.ndarray) -> ActiveSet:
        """The kernels active at the state (1, 4) of learner 0 (``learners`` is ``[0]``)."""
        if len(learners) != 1 or learners[0] != 0:
            raise ValueError(f"the compiled index serves learner 0 alone, got {learners}")
        if states.shape != (1, LAYOUT_DIMS):
            raise ValueError(f"one state of {LAYOUT_DIMS} values, got shape {states.shape}")
        state = states[0]
        if state.dtype != np.float64 or not state.flags.c_contiguous:
            state = np.ascontiguousarray(state, dtype=np.float64)
        n, self.pool = _lookup(state, self.centers, self.radii2, self.h, self.cells,
                               self.reach, self.starts, self.members, self.cell_start,
                               self.cell_count, self.pool, self.used, self.scratch, self.found)
        return ActiveSet(rows=self.zero_rows[:n], ids=self.found[:n].copy(),
                         counts=np.array([n], dtype=np.int64))

    def active_ids(self, learner: int, state: np.ndarray) -> np.ndarray:
        """Sorted kernel indices active at one state (as GridIndex.active_ids)."""
        return self.active(np.array([learner]), np.asarray(state, dtype=float)[None, :]).ids


class LayoutQField(QField):
    """A QField of one learner whose eq. 1 (:meth:`q_values_flat`) and eq. 5
    (:meth:`update`) run compiled (``_q_values``, ``_eq5``), bit for bit QField's; its
    weights, journal, commit and rollback are QField's own."""

    def __init__(self, n_learners: int, n_kernels: int, dims: int) -> None:
        if n_learners != 1:
            raise ValueError(f"the compiled Q field serves one learner, not {n_learners}")
        super().__init__(n_learners, n_kernels, dims)
        self.journal = self.learner_journal(0)
        """Views of the weights, backup and dirty flags (QField writes them in place)."""

    def q_values_flat(self, active: ActiveSet) -> np.ndarray:
        """Q as (n, 2·dims), as QField.q_values_flat."""
        out = np.empty((active.counts.size, 2 * self.dims))
        _q_rows(self.weights, active.ids, active.counts, out)
        return out

    def update(self, active: ActiveSet, columns: np.ndarray, targets: np.ndarray,
               learning_rate: float, reference: np.ndarray | None = None,
               rows_learning: np.ndarray | None = None) -> None:
        """Eq. 5 for the kernels active in s, as QField.update (same arguments)."""
        n = active.counts.size
        shape = (n, self.dims)
        columns = _rows_of(columns, shape, np.int64)
        targets = _rows_of(targets, shape, np.float64)
        mean_rule = reference is not None
        reference = _rows_of(reference, shape, np.float64) if mean_rule else targets
        if rows_learning is not None:
            learning = _rows_of(rows_learning, (n,), np.bool_)
        elif n == 1:
            learning = _ONE_ROW_LEARNS
        else:
            learning = np.ones(n, dtype=np.bool_)
        if self.journal.weights.base is not self.weights:  # never, unless replaced outright
            self.journal = self.learner_journal(0)
        _update_rows(self.journal.weights, self.journal.backup, self.journal.dirty,
                     active.ids, active.counts, columns, targets, reference, mean_rule,
                     learning, float(learning_rate))


_ONE_ROW_LEARNS = np.ones(1, dtype=np.bool_)
_ONE_ROW_LEARNS.flags.writeable = False


def _rows_of(values: np.ndarray, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """``values`` as a C-contiguous array of ``shape`` for numba, which checks no bounds."""
    array = np.asarray(values)
    if array.shape != shape:
        raise ValueError(f"expected shape {shape}, got {array.shape}")
    if array.dtype != dtype or not array.flags.c_contiguous:
        array = np.ascontiguousarray(array, dtype=dtype)
    return array


@njit(cache=True)
def _lookup(s: np.ndarray, centers: np.ndarray, radii2: np.ndarray, h: float, cells: int,
            reach: int, starts: np.ndarray, members: np.ndarray, cell_start: np.ndarray,
            cell_count: np.ndarray, pool: np.ndarray, used: np.ndarray, scratch: np.ndarray,
            out: np.ndarray) -> tuple[int, np.ndarray]:
    """_active called from Python (plain arrays: a NamedTuple costs more to pass in)."""
    grid = _Grid(h, cells, reach, starts, members, cell_start, cell_count)
    return _active(s, centers, radii2, grid, pool, used, scratch, out)


@njit(cache=True)
def _q_rows(weights: np.ndarray, ids: np.ndarray, counts: np.ndarray, out: np.ndarray) -> None:
    """_q_values for each state of an ActiveSet (its ids grouped by row, in order)."""
    first = 0
    for i in range(counts.size):
        _q_values(weights, ids[first:], counts[i], out[i])
        first += counts[i]


@njit(cache=True)
def _update_rows(weights: np.ndarray, backup: np.ndarray, dirty: np.ndarray, ids: np.ndarray,
                 counts: np.ndarray, columns: np.ndarray, targets: np.ndarray,
                 reference: np.ndarray, mean_rule: bool, learning: np.ndarray,
                 learning_rate: float) -> None:
    """_eq5 for each learning state of an ActiveSet (no journal list: QField's commit and
    rollback scan the dirty flags)."""
    no_journal = np.empty(0, dtype=np.int64)
    first = 0
    for i in range(counts.size):
        if learning[i]:
            _eq5(weights, backup, dirty, ids[first:], counts[i], columns[i], targets[i],
                 reference[i], mean_rule, learning_rate, no_journal, 0)
        first += counts[i]


# -- the compiled loop ---------------------------------------------------------------------------
# Float expressions below follow the numpy code they replace term by term; the comments name it.

@njit(cache=True)
def _np_max(a: float, b: float) -> float:  # np.maximum's choice on ties and NaN
    return a if (a >= b or a != a) else b


@njit(cache=True)
def _np_min(a: float, b: float) -> float:  # np.minimum's choice on ties and NaN
    return a if (a <= b or a != a) else b


@njit(cache=True)
def _norm4(v0: float, v1: float, v2: float, v3: float) -> float:
    # np.sqrt(np.einsum("nd,nd->n", v, v)) for d = 4: einsum sums in two lanes.
    return np.sqrt((v0 * v0 + v2 * v2) + (v1 * v1 + v3 * v3))


@njit(cache=True)
def _dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    # np.einsum("nd,nd->n", a, b) for d = 3.
    return (a0 * b0 + a2 * b2) + a1 * b1


@njit(cache=True)
def _block_sum(weights: np.ndarray, rows: np.ndarray, lo: int, n: int, col: int) -> float:
    """numpy's pairwise sum of weights[rows[lo:lo + n], col] for n ≤ 128 (8 accumulators)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += weights[rows[i], col]
        return res
    r0, r1 = weights[rows[lo], col], weights[rows[lo + 1], col]
    r2, r3 = weights[rows[lo + 2], col], weights[rows[lo + 3], col]
    r4, r5 = weights[rows[lo + 4], col], weights[rows[lo + 5], col]
    r6, r7 = weights[rows[lo + 6], col], weights[rows[lo + 7], col]
    i = 8
    while i < n - n % 8:
        at = lo + i
        r0 += weights[rows[at], col]
        r1 += weights[rows[at + 1], col]
        r2 += weights[rows[at + 2], col]
        r3 += weights[rows[at + 3], col]
        r4 += weights[rows[at + 4], col]
        r5 += weights[rows[at + 5], col]
        r6 += weights[rows[at + 6], col]
        r7 += weights[rows[at + 7], col]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += weights[rows[lo + i], col]
        i += 1
    return res


@njit(cache=True)
def _pairwise(weights: np.ndarray, rows: np.ndarray, lo: int, n: int, col: int) -> float:
    """numpy's pairwise sum: above 128 terms, the sum of the two halves (split at a multiple
    of 8), evaluated with an explicit stack (numba's cache does not take recursion)."""
    if n <= 128:
        return _block_sum(weights, rows, lo, n, col)
    tasks = np.empty((192, 3), dtype=np.int64)  # (lo, n, combine?)
    values = np.empty(192)
    top, filled = 0, 0
    tasks[0, 0], tasks[0, 1], tasks[0, 2] = lo, n, 0
    top = 1
    while top:
        top -= 1
        t_lo, t_n, combine = tasks[top, 0], tasks[top, 1], tasks[top, 2]
        if combine:
            filled -= 1
            values[filled - 1] = values[filled - 1] + values[filled]
        elif t_n <= 128:
            values[filled] = _block_sum(weights, rows, t_lo, t_n, col)
            filled += 1
        else:
            half = t_n // 2
            half -= half % 8
            tasks[top, 0], tasks[top, 1], tasks[top, 2] = t_lo, t_n, 1
            tasks[top + 1, 0], tasks[top + 1, 1], tasks[top + 1, 2] = t_lo + half, t_n - half, 0
            tasks[top + 2, 0], tasks[top + 2, 1], tasks[top + 2, 2] = t_lo, half, 0
            top += 3
    return values[0]


@njit(cache=True)
def _q_values(weights: np.ndarray, rows: np.ndarray, n: int, out: np.ndarray) -> None:
    """Eq. 1 as QField.q_values_flat: np.add.reduceat (first row, then a pairwise sum of the
    rest) divided by the count; 0 where no kernel is active."""
    for col in range(out.size):
        if n == 0:
            out[col] = 0.0
        else:
            out[col] = (weights[rows[0], col] + _pairwise(weights, rows, 1, n - 1, col)) / n


@njit(cache=True)
def _hand(s: np.ndarray, arm: _Arm, out: np.ndarray) -> None:
    """PaperArm.hand: two segments u(α, φ) = (cos φ cos α, cos φ sin α, sin φ)."""
    a0 = s[0] * arm.rad_per_unit
    a1 = s[1] * arm.rad_per_unit
    a2 = s[2] * arm.rad_per_unit
    a3 = s[3] * arm.rad_per_unit
    c1 = np.cos(a1)
    c3 = np.cos(a3)
    out[0] = arm.upper * (c1 * np.cos(a0)) + arm.fore * (c3 * np.cos(a2))
    out[1] = arm.upper * (c1 * np.sin(a0)) + arm.fore * (c3 * np.sin(a2))
    out[2] = arm.upper * np.sin(a1) + arm.fore * np.sin(a3)


@njit(cache=True)
def _touches(begin: np.ndarray, end: np.ndarray, arm: _Arm) -> bool:
    """paper_arm.segment_touches_sphere for one hand path."""
    t = arm.target
    p0, p1, p2 = end[0] - begin[0], end[1] - begin[1], end[2] - begin[2]
    length2 = _dot3(p0, p1, p2, p0, p1, p2)
    u = _dot3(t[0] - begin[0], t[1] - begin[1], t[2] - begin[2], p0, p1, p2)
    u = u / _np_max(length2, 1e-300)
    u = _np_min(_np_max(u, 0.0), 1.0)
    c0 = begin[0] + u * p0 - t[0]
    c1 = begin[1] + u * p1 - t[1]
    c2 = begin[2] + u * p2 - t[2]
    return _dot3(c0, c1, c2, c0, c1, c2) <= arm.radius2


@njit(cache=True)
def _distance_reward(distance: float, reward: _Reward) -> float:
    return reward.slope * _np_max(0.0, reward.offset - distance)


@njit(cache=True)
def _step_reward(previous: float, current: float, touched: bool, origin: float,
                 reward: _Reward) -> float:
    """rewards.step_reward for one learner (structures by their index in REWARD_STRUCTURES)."""
    s = reward.structure
    approached = current < previous
    if s == 0:  # A
        r = 0.0
    elif s == 1 or s == 2:  # B, C
        r = _distance_reward(current, reward)
    elif s == 3:  # D
        r = _distance_reward(current, reward) if approached else 0.0
    elif s == 4:  # D_const
        r = reward.constant_reward if approached else 0.0
    elif s == 5:  # D_away
        dist = _distance_reward(current, reward)
        if approached:
            r = dist
        elif current > previous + reward.away_threshold:
            r = -dist
        else:
            r = 0.0
    else:  # E
        relative = (previous - current) / _np_max(origin, 1e-12)
        r = _np_min(_np_max(reward.gain * relative, 0.0), 1.0)
    if s != 1 and reward.touch_bonus and touched:
        r = reward.touch_reward
    return r


@njit(cache=True)
def _cell_of(s: np.ndarray, h: float, cells: int) -> int:
    """The grid cell (flat index) of a posture or kernel centre, clamped into the grid."""
    key = 0
    for d in range(4):
        i = int(np.floor(s[d] / h))
        i = min(max(i, 0), cells - 1)
        key = key * cells + i
    return key


@njit(cache=True)
def _bucket_centres(centers: np.ndarray, h: float, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Kernels sorted by the cell of their centre (counting sort): starts and members."""
    k_count = centers.shape[0]
    keys = np.empty(k_count, dtype=np.int64)
    starts = np.zeros(cells**4 + 1, dtype=np.int64)
    for k in range(k_count):
        key = _cell_of(centers[k], h, cells)
        keys[k] = key
        starts[key + 1] += 1
    for c in range(cells**4):
        starts[c + 1] += starts[c]
    fill = starts[:-1].copy()
    members = np.empty(k_count, dtype=np.int64)
    for k in range(k_count):
        members[fill[keys[k]]] = k
        fill[keys[k]] += 1
    return starts, members


@njit(cache=True)
def _fill_cell(cell: int, centers: np.ndarray, radii2: np.ndarray, h: float, cells: int,
               reach: int, starts: np.ndarray, members: np.ndarray, out: np.ndarray) -> int:
    """The kernels whose sphere touches the cell's box (a superset of those active at any
    state in it), ascending; returns how many were written to ``out``."""
    coords = np.empty(4, dtype=np.int64)
    rest = cell
    for d in range(3, -1, -1):
        coords[d] = rest % cells
        rest //= cells
    n = 0
    for o0 in range(-reach, reach + 1):
        i0 = coords[0] + o0
        if i0 < 0 or i0 >= cells:
            continue
        for o1 in range(-reach, reach + 1):
            i1 = coords[1] + o1
            if i1 < 0 or i1 >= cells:
                continue
            for o2 in range(-reach, reach + 1):
                i2 = coords[2] + o2
                if i2 < 0 or i2 >= cells:
                    continue
                for o3 in range(-reach, reach + 1):
                    i3 = coords[3] + o3
                    if i3 < 0 or i3 >= cells:
                        continue
                    key = ((i0 * cells + i1) * cells + i2) * cells + i3
                    for m in range(starts[key], starts[key + 1]):
                        k = members[m]
                        gap2 = 0.0
                        for d in range(4):
                            g = abs(centers[k, d] - (coords[d] + 0.5) * h) - 0.5 * h
                            if g > 0.0:
                                gap2 += g * g
                        if gap2 <= radii2[k] * (1.0 + 1e-9) + 1e-6:
                            out[n] = k
                            n += 1
    out[:n].sort()
    return n


class _Grid(NamedTuple):
    h: float
    cells: int
    reach: int
    starts: np.ndarray
    members: np.ndarray
    cell_start: np.ndarray
    cell_count: np.ndarray


@njit(cache=True)
def _active(s: np.ndarray, centers: np.ndarray, radii2: np.ndarray, grid: _Grid,
            pool: np.ndarray, used: np.ndarray, scratch: np.ndarray,
            out: np.ndarray) -> tuple[int, np.ndarray]:
    """GridIndex.active / BruteForceIndex.active for one learner: its kernels k (ascending,
    also its rows in QField.learner_journal) active at ``s``, by the distance test of
    kernels.squared_distances (axes summed in order) against r², on the cell's candidates."""
    cell = _cell_of(s, grid.h, grid.cells)
    if grid.cell_start[cell] < 0:
        n = _fill_cell(cell, centers, radii2, grid.h, grid.cells, grid.reach, grid.starts,
                       grid.members, scratch)
        if used[0] + n > pool.size:
            bigger = np.empty(max(2 * pool.size, used[0] + n), dtype=np.int64)
            bigger[: used[0]] = pool[: used[0]]
            pool = bigger
        pool[used[0]: used[0] + n] = scratch[:n]
        grid.cell_start[cell] = used[0]
        grid.cell_count[cell] = n
        used[0] += n
    first = grid.cell_start[cell]
    found = 0
    for m in range(first, first + grid.cell_count[cell]):
        k = pool[m]
        diff = centers[k, 0] - s[0]
        total = diff * diff
        for d in range(1, 4):
            diff = centers[k, d] - s[d]
            total += diff * diff
        if total <= radii2[k]:
            out[found] = k
            found += 1
    return found, pool


@njit(cache=True)
def _eq5(weights: np.ndarray, backup: np.ndarray, dirty: np.ndarray, active: np.ndarray,
         n_active: int, columns: np.ndarray, targets: np.ndarray, reference: np.ndarray,
         mean_rule: bool, learning_rate: float, journal: np.ndarray, journaled: int) -> int:
    """QField.update for one state: θ ← θ + μ(target − θ) (or − Q(s, a), the mean rule) on
    unit ``columns[j]`` of each of the ``n_active`` kernels in ``active``, each row backed up
    and flagged dirty before its first write. A dirty row is also appended to ``journal``
    (unless it is empty); returns the journal's new length."""
    for i in range(n_active):
        row = active[i]
        if not dirty[row]:
            backup[row, :] = weights[row, :]
            dirty[row] = True
            if journal.size:
                journal[journaled] = row
                journaled += 1
        for j in range(columns.size):
            col = columns[j]
            old = weights[row, col]
            base_value = reference[j] if mean_rule else old
            weights[row, col] = old + learning_rate * (targets[j] - base_value)
    return journaled


@njit(cache=True)
def _draw(rng: np.random.Generator, buffer: np.ndarray, pos: int, out: np.ndarray) -> int:
    """NormalStreams.draw for one learner: the next buffered vector, refilling the buffer
    (row by row, as rng.standard_normal(buffer.shape)) as soon as it is used up."""
    out[:] = buffer[pos]
    pos += 1
    if pos == buffer.shape[0]:
        for i in range(buffer.shape[0]):
            for j in range(buffer.shape[1]):
                buffer[i, j] = rng.standard_normal()
        pos = 0
    return pos


@njit(cache=True)
def _outside(p: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    for d in range(4):  # noqa: SIM110 (numba compiles no generator expressions)
        if p[d] < low[d] or p[d] > high[d]:
            return True
    return False


@njit(cache=True)
def _run_learner(trials, learn, centers, radii2, weights, backup, dirty, rng, buffer,
                 pos, start, start_hand, start_distance, low, high, arm, action, learning, reward,
                 limit, out_steps, out_reached, out_limit, out_returns, out_retries):
    """One learner's whole run (learners.batch.LearnerBatch.run for one row) on its
    QField.learner_journal arrays and NormalStreams.learner_stream; returns the position in
    its normal-vector buffer afterwards (for NormalStreams.set_position)."""
    k_count = centers.shape[0]
    max_radius = np.sqrt(radii2.max()) if k_count else 0.0
    h = float(max(1.0, (high.max() - low.min()) / _CELLS_PER_AXIS))
    cells = _CELLS_PER_AXIS
    starts, members = _bucket_centres(centers, h, cells)
    grid = _Grid(h, cells, int(np.floor(max_radius / h)) + 1, starts, members,
                 np.full(cells**4, -1, dtype=np.int64), np.zeros(cells**4, dtype=np.int64))
    pool = np.empty(1 << 16, dtype=np.int64)
    used_pool = np.zeros(1, dtype=np.int64)
    scratch = np.empty(k_count, dtype=np.int64)
    # The rows this learner has journaled (dirty) so far, kept to the invariant of
    # qfield.LearnerJournal: backed up and flagged before their first write in a trial.
    journal = np.empty(k_count, dtype=np.int64)
    journaled = 0
    for k in range(k_count):
        if dirty[k]:
            journal[journaled] = k
            journaled += 1
    start_active = np.empty(k_count, dtype=np.int64)
    n_start, pool = _active(start, centers, radii2, grid, pool, used_pool, scratch,
                            start_active)
    active = np.empty(k_count, dtype=np.int64)
    new_active = np.empty(k_count, dtype=np.int64)
    q = np.empty(8)
    q_new = np.empty(8)
    state = np.empty(4)
    new = np.empty(4)
    prev = np.empty(4)
    intended = np.empty(4)
    executed = np.empty(4)
    hand = np.empty(3)
    new_hand = np.empty(3)
    delta = np.empty(4)
    targets = np.empty(4)
    reference = np.empty(4)
    columns = np.empty(4, dtype=np.int64)
    fb = np.empty(4)
    nz = np.empty(4)
    v = np.empty(4)
    path_limit = limit.initial
    sl = action.step_length
    for t in range(trials):
        learning_now = learn[t]
        state[:] = start
        hand[:] = start_hand
        distance = start_distance
        prev[:] = 0.0
        steps = 0
        ret = 0.0
        retries = 0
        n_active = n_start
        active[:n_active] = start_active[:n_start]
        while True:
            # Q(s), Δ and the normalised step (eqs. 1-3: QField.q_values_flat,
            # NormalStreams.draw_pair, actions.normalised_steps), or a random direction.
            _q_values(weights, active, n_active, q)
            for j in range(4):
                delta[j] = q[2 * j] - q[2 * j + 1]
            pos = _draw(rng, buffer, pos, fb)
            pos = _draw(rng, buffer, pos, nz)
            norm = _norm4(delta[0], delta[1], delta[2], delta[3])
            if norm <= 0.0 or n_active <= 0:
                fnorm = _np_max(_norm4(fb[0], fb[1], fb[2], fb[3]), 1e-300)
                for j in range(4):
                    intended[j] = sl * (fb[j] / fnorm)
            else:
                for j in range(4):
                    intended[j] = sl * (delta[j] / norm)
            # Eq. 4 and the motor noise (actions.smooth, actions.motor_noise).
            for j in range(4):
                intended[j] = action.smoothing * intended[j] + action.keep_previous * prev[j]
            if action.noise_fraction == 0.0:
                for j in range(4):
                    new[j] = state[j] + intended[j] + 0.0
            elif action.per_component:
                for j in range(4):
                    new[j] = state[j] + intended[j] + (
                        action.noise_fraction * abs(intended[j]) * nz[j])
            else:
                scale = action.noise_fraction * _norm4(
                    intended[0], intended[1], intended[2], intended[3]) / action.mean_norm
                for j in range(4):
                    new[j] = state[j] + intended[j] + scale * nz[j]
            # Random retry at the borders (actions.retry_inside).
            tries = 0
            if _outside(new, low, high):
                attempt = 0
                while True:
                    if attempt >= action.max_retries:
                        new[:] = state
                        break
                    pos = _draw(rng, buffer, pos, v)
                    vnorm = _np_max(_norm4(v[0], v[1], v[2], v[3]), 1e-300)
                    for j in range(4):
                        new[j] = state[j] + sl * (v[j] / vnorm)
                    tries += 1
                    attempt += 1
                    if not _outside(new, low, high):
                        break
            for j in range(4):
                executed[j] = new[j] - state[j]
            if action.smooth_executed:
                prev[:] = executed
            else:
                prev[:] = intended
            # The new posture: hand, distance, touch, reward.
            _hand(new, arm, new_hand)
            d0 = new_hand[0] - arm.target[0]
            d1 = new_hand[1] - arm.target[1]
            d2 = new_hand[2] - arm.target[2]
            dist2 = _dot3(d0, d1, d2, d0, d1, d2)
            touched = _touches(hand, new_hand, arm) if arm.swept else dist2 <= arm.radius2
            new_distance = np.sqrt(dist2)
            r = _step_reward(distance, new_distance, touched, start_distance, reward)
            n_new, pool = _active(new, centers, radii2, grid, pool, used_pool, scratch,
                                  new_active)
            if learning_now:
                # Constraint punishment per angle (rewards.constraint_punishment/unit_rewards).
                worst = 0.0
                for j in range(4):
                    if reward.punishment_max == 0.0:
                        p = 0.0
                    else:
                        border = _np_min(new[j] - low[j], high[j] - new[j])
                        p = reward.punishment_max * _np_min(
                            _np_max(1.0 - border / reward.zone[j], 0.0), 1.0)
                    targets[j] = r - p
                    worst = p if j == 0 else _np_max(worst, p)
                if reward.shared:
                    for j in range(4):
                        targets[j] = (r - worst) + 0.0
                needs_next = learning.discount != 0.0
                for j in range(4):
                    columns[j] = 2 * j + (1 if executed[j] < 0 else 0)
                    if targets[j] == 0.0 and np.signbit(targets[j]):
                        needs_next = True
                if needs_next:
                    _q_values(weights, new_active, n_new, q_new)
                    for j in range(4):
                        q_next = q_new[columns[j]]
                        if touched and not learning.bootstrap_at_touch:
                            q_next = 0.0
                        targets[j] = targets[j] + learning.discount * q_next
                if learning.mean_rule:
                    for j in range(4):
                        reference[j] = q[columns[j]]
                # Eq. 5 on the units along the executed directions, journaled for the undo
                # (QField.update).
                journaled = _eq5(weights, backup, dirty, active, n_active, columns, targets,
                                 reference, learning.mean_rule, learning.learning_rate,
                                 journal, journaled)
            state[:] = new
            hand[:] = new_hand
            distance = new_distance
            steps += 1
            ret += r
            retries += tries
            active, new_active = new_active, active
            n_active = n_new
            if touched or steps >= path_limit:
                break
        out_steps[t] = steps
        out_reached[t] = touched
        out_limit[t] = path_limit
        out_returns[t] = ret
        out_retries[t] = retries
        # The end of a learning trial: QField.commit, or QField.rollback of a failure.
        if learning_now:
            undo = not touched and limit.undo_failed
            for i in range(journaled):
                row = journal[i]
                if undo and limit.undo_keeps_decreases:
                    weights[row, :] = np.minimum(weights[row, :], backup[row, :])
                elif undo:
                    weights[row, :] = backup[row, :]
                dirty[row] = False
            journaled = 0
        # Eq. 7 (learning.next_path_limit).
        if limit.fixed:
            path_limit = limit.initial
        elif touched:
            path_limit = max(1, int(np.ceil(limit.success_factor * steps)))
        else:
            path_limit = path_limit + limit.failure_increment
    return pos

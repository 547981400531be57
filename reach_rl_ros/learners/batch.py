"""The paper's trial, written once: :class:`TrialStepper`, the step of a batch of learners.

Each learner has its own kernel layout, weights, random stream and trial sequence; stepping
them together only shares the numpy calls, so a learner's run is identical whether it runs
alone or beside 49 others (tested). One step, for every learner with a running trial:

1. :meth:`TrialStepper.propose`: Q(s) from the active kernels (eq. 1), Δ (eq. 2), the
   normalised step (eq. 3) — or a random direction where Δ is all zero —, smoothing (eq. 4),
   motor noise;
2. :meth:`TrialStepper.retry`: a random step where the proposal leaves the box or the
   environment rejects it (the paper's retry at its constraints);
3. :meth:`TrialStepper.observe`: the reward of the posture reached, minus the constraint
   punishment, and eq. 5 on the four units along the executed directions, for all kernels
   active in s;
4. :meth:`TrialStepper.end_trial`: at a touch or the path-length limit, the trial's learning
   is kept or undone and the next limit set (eq. 7).

Two drivers step it: :meth:`LearnerBatch.run` against an environment it calls (the
experiments), and :class:`~reach_rl_ros.learners.agent.ReachingAgent`, a batch of one stepped
by measurements (the ROS nodes, coaching). The compiled engine
(:mod:`reach_rl_ros.learners.compiled`) is a port of :meth:`LearnerBatch.run`.
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np

from reach_rl_ros.config import (
    ENGINES,
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.core.actions import (
    NormalStreams,
    action_deltas,
    motor_noise,
    normalised_steps,
    random_steps,
    retry_inside,
    smooth,
    unit_rows,
)
from reach_rl_ros.core.kernels import (
    ActiveSet,
    BruteForceIndex,
    GridIndex,
    KernelLayout,
    learner_streams,
    make_index,
)
from reach_rl_ros.core.learning import coach_update, end_trial, eq5_update
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.core.rewards import punished_rewards, resolve_reward, step_reward
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.learners.records import TrialRecords

Feasible = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``feasible(postures, origins)``: which postures an environment can reach (e.g. joint limits)."""


def load_compiled(requested: str) -> ModuleType | None:
    """The compiled module for engine ``requested`` (one of ENGINES, not "numpy"), or None
    where "auto" must take numpy because numba is missing ("compiled": a RuntimeError)."""
    if requested not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {requested!r}")
    try:
        from reach_rl_ros.learners import compiled
    except ImportError as exc:
        if requested == "compiled":
            raise RuntimeError(f"engine 'compiled' needs numba ({exc}); install numba, or use "
                               "engine 'numpy' or 'auto'") from exc
        return None
    return compiled


def select_engine(requested: str, batch: LearnerBatch, trace_learner: int | None) -> str:
    """The engine that will run ``batch``: "numpy" or "compiled" (see ProtocolConfig.engine).

    "compiled" is an error, naming why, where numba is missing or the run is not supported;
    "auto" then quietly takes numpy.
    """
    if requested == "numpy":
        return "numpy"
    compiled = load_compiled(requested)
    if compiled is None:
        return "numpy"
    reason = compiled.unsupported(batch, trace_learner)
    if reason is None:
        return "compiled"
    if requested == "compiled":
        raise ValueError(f"{reason}; use engine 'numpy' or 'auto'")
    return "numpy"


class TrialStepper:
    """The running trials of some learners of a batch, and the paper's step on them.

    Row i of every array belongs to learner ``learners[i]``; only learners with a running
    trial have a row. The arrays are the trials' whole state, so a driver can reset a row for
    the learner's next trial or drop it (:meth:`compact`) between steps. Without a Q field and
    index (``None``) it is a mover only: :meth:`propose_along` given directions, no learning
    (the straight-line oracle).
    """

    def __init__(self, q_field: QField | None, index: object | None, streams: NormalStreams,
                 action: ActionConfig, learning: LearningConfig, reward: RewardConfig,
                 limit_config: PathLimitConfig, low: np.ndarray, high: np.ndarray,
                 learners: np.ndarray, state: np.ndarray, distance: np.ndarray,
                 limit: np.ndarray) -> None:
        self.q_field, self.index, self.streams = q_field, index, streams
        self.action, self.learning, self.reward = action, learning, reward
        self.limit_config = limit_config
        self.low, self.high = low, high
        m, dims = state.shape
        self.learners = learners
        self.state = state
        self.distance = distance
        self.origin_distance = distance.copy()
        """The hand's distance at the start of each trial (reward E is relative to it)."""
        self.previous_step = np.zeros((m, dims))
        self.steps = np.zeros(m, dtype=np.int64)
        self.returns = np.zeros(m)
        self.retries = np.zeros(m, dtype=np.int64)
        self.limit = limit
        """The step limit in force for each row's trial (eq. 7's path-length limit)."""
        self.active = None if index is None else index.active(learners, state)
        self.step_tries: np.ndarray | None = None
        """Random retries of the current step per row (a step may use ``max_retries`` in
        all); None while the step has needed none."""
        self.q = np.zeros((m, 2 * dims))
        self.intended = np.zeros((m, dims))
        self.virtual: np.ndarray | None = None
        self.previous_virtual = np.zeros((m, dims))

    # -- one step ---------------------------------------------------------------------------
    def propose(self, teacher_step: np.ndarray | None = None) -> np.ndarray:
        """Eqs. 1–4 and the motor noise: the posture each row moves to, before any retry.

        With ``teacher_step`` (rows, dims: a coach's normalised steps) the rows execute the
        teacher's step instead; their own step becomes the virtual one (smoothed with their
        own previous virtual step, not executed) that coached learning compares it with.
        """
        act = self.action
        fallback, normals = self.streams.draw_pair(self.learners)
        own = self._own_step(fallback)
        if teacher_step is None:
            intended = smooth(own, self.previous_step, act.smoothing)  # eq. 4
        else:
            self.virtual = smooth(own, self.previous_virtual, act.smoothing)
            intended = smooth(teacher_step, self.previous_step, act.smoothing)
        self.intended = intended
        self.step_tries = None
        return self.state + intended + motor_noise(intended, normals, act)

    def intend(self) -> np.ndarray:
        """Eqs. 1–4 without the motor noise: the step (rows, dims) each row means to take, for
        an environment that adds the noise and the retry itself (a Gymnasium env).

        It draws the fallback direction only; an environment drawing the noise next from the
        same stream gets the vector :meth:`propose` would have used (``draw_pair`` equals two
        draws), so the two ways of stepping see the same random numbers.
        """
        own = self._own_step(self.streams.draw(self.learners))
        self.intended = smooth(own, self.previous_step, self.action.smoothing)  # eq. 4
        self.step_tries = None
        return self.intended

    def propose_along(self, directions: np.ndarray) -> np.ndarray:
        """Steps of the step length along given ``directions`` (rows, dims), smoothed (eq. 4)
        and with motor noise: the movement model without a policy."""
        act = self.action
        current = act.step_length * unit_rows(directions)
        self.intended = smooth(current, self.previous_step, act.smoothing)
        self.step_tries = None
        return self.state + self.intended + motor_noise(
            self.intended, self.streams.draw(self.learners), act)

    def virtual_step(self, teacher_step: np.ndarray) -> None:
        """A step someone else executes (the coaching experiment's teacher): only the rows'
        own virtual steps are formed (eqs. 1–4 without noise), for coached learning."""
        own = self._own_step(self.streams.draw(self.learners))
        self.virtual = smooth(own, self.previous_virtual, self.action.smoothing)
        self.intended = teacher_step

    def _own_step(self, fallback: np.ndarray) -> np.ndarray:
        """Eqs. 1–3 at the rows' states: the normalised step along Δ, or along ``fallback``
        where Δ is all zero; keeps Q(s) for eq. 5."""
        self.q = self.q_field.q_values_flat(self.active)
        own, _ = normalised_steps(action_deltas(self.q), self.action.step_length, fallback,
                                  self.active.counts)
        return own

    def retry(self, proposal: np.ndarray, feasible: Feasible | None = None) -> np.ndarray:
        """The proposals themselves where allowed; elsewhere random steps from the state until
        one is inside the box (and ``feasible``), or the state after ``max_retries``."""
        if feasible is None and not (np.count_nonzero(proposal < self.low)
                                     or np.count_nonzero(proposal > self.high)):
            return proposal
        used = 0 if self.step_tries is None else int(self.step_tries.max())
        new, tries = retry_inside(self.state, proposal, self.low, self.high, self.learners,
                                  self.streams, self.action.step_length,
                                  self.action.max_retries - used, feasible)
        self._count_tries(tries)
        return new

    def retry_refused(self) -> np.ndarray:
        """A robot could not reach the last proposal: a random step from the state instead
        (kept inside the box), or the state once the step's ``max_retries`` are used up.
        A batch of one only."""
        if self.step_tries is not None and self.step_tries[0] >= self.action.max_retries:
            return self.state.copy()
        first = random_steps(self.state, self.learners, self.streams, self.action.step_length)
        self._count_tries(np.ones(self.learners.size, dtype=np.int64))
        return self.retry(first)

    def _count_tries(self, tries: np.ndarray) -> None:
        self.step_tries = tries if self.step_tries is None else self.step_tries + tries
        self.retries += tries

    def observe(self, new: np.ndarray, new_distance: np.ndarray, touched: np.ndarray,
                extra_punishment: np.ndarray | None = None,
                learning_now: np.ndarray | None = None,
                coach: CoachRule | None = None,
                rewards: tuple[np.ndarray, np.ndarray] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """The postures reached: the reward, the learning (eq. 5, or with ``coach`` the
        coached rule of eqs. 8–9), and the step taken. ``learning_now`` (rows,) says which
        rows learn (None: all). ``rewards`` are the step rewards (rows,) and the rewards each
        unit learns from (rows, dims) when an environment computed them (a Gymnasium env owns
        its reward); None: from the stepper's reward configuration and ``extra_punishment``.
        Returns the rewards and which rows' trials ended."""
        act = self.action
        state = self.state
        executed = new - state
        self.previous_step = executed if act.smooth_with == "executed" else self.intended
        if rewards is None:
            r = step_reward(self.distance, new_distance, touched, self.origin_distance,
                            self.reward)
        else:
            r = rewards[0]
        new_active = None if self.index is None else self.index.active(self.learners, new)
        learns = learning_now is None or bool(np.count_nonzero(learning_now))
        if coach is not None:
            if learns:
                coach_update(self.q_field, self.active, new_active, self.intended,
                             self.virtual, coach, act.step_length, self.learning.learning_rate)
            self.previous_virtual = self.virtual
        elif learns:
            r_units = (punished_rewards(r, new, self.low, self.high, self.reward,
                                        extra_punishment) if rewards is None else rewards[1])
            eq5_update(self.q_field, self.active, self.q, executed, r_units,
                       lambda: self.q_field.q_values_flat(new_active), touched, self.learning,
                       None if learning_now is None or learning_now.all() else learning_now)
        self.state = new
        self.distance = new_distance
        self.steps += 1
        self.returns += r
        self.active = new_active
        return r, touched | (self.steps >= self.limit)

    def end_trial(self, row: int, reached: bool, learned: bool) -> int:
        """Keep or undo the row's trial (:func:`~reach_rl_ros.core.learning.end_trial`);
        returns the next path-length limit (eq. 7)."""
        return end_trial(self.q_field, int(self.learners[row]), reached, learned,
                         int(self.steps[row]), int(self.limit[row]), self.limit_config)

    # -- between steps ----------------------------------------------------------------------
    def own_arrays(self) -> None:
        """Copy the arrays a step may share with its inputs, before rows are reset in place."""
        self.state, self.distance = self.state.copy(), self.distance.copy()
        self.previous_step = self.previous_step.copy()

    def restart_row(self, row: int, state: np.ndarray, distance: float) -> None:
        """The row's learner starts its next trial at ``state`` (its active set is the
        driver's to set: :attr:`active`)."""
        self.steps[row] = 0
        self.returns[row] = 0.0
        self.retries[row] = 0
        self.state[row] = state
        self.distance[row] = distance
        self.previous_step[row] = 0.0
        self.previous_virtual[row] = 0.0

    def compact(self, keep: np.ndarray) -> None:
        """Drop the rows whose learners have no trial left."""
        self.learners = self.learners[keep]
        if self.active is not None:
            self.active = self.active.select(keep)
        for name in ("state", "distance", "origin_distance", "previous_step", "steps",
                     "returns", "retries", "limit", "q", "intended",
                     "previous_virtual"):
            setattr(self, name, getattr(self, name)[keep])
        if self.step_tries is not None:
            self.step_tries = self.step_tries[keep]


class LearnerBatch:
    """B learners on one environment, each seeded on its own."""

    def __init__(self, env: Environment, seeds: list[int | tuple[int, ...]],
                 kernels: KernelConfig, action: ActionConfig, learning: LearningConfig,
                 reward: RewardConfig, path_limit: PathLimitConfig) -> None:
        self.env = env
        self.kernels_config = kernels
        self.action = action
        self.learning = learning
        # C1's slope depends on the target's radius (core.rewards.resolve_reward)
        self.reward = resolve_reward(reward, getattr(env, "radius", None))
        self.limit_config = path_limit
        self.n = len(seeds)
        self.dims = env.dims
        layout_rngs, step_rngs, fire_rngs = zip(*(learner_streams(seed) for seed in seeds))
        self.layouts = [KernelLayout.sample(kernels, self.dims, rng) for rng in layout_rngs]
        self.index = make_index(self.layouts, kernels, list(fire_rngs))
        self.q = QField(self.n, kernels.count, self.dims)
        self.streams = NormalStreams(list(step_rngs), self.dims)
        self.last_engine = "numpy"
        """The engine that ran the last :meth:`run`."""

    # -- the protocol -------------------------------------------------------------------------
    def run(self, trials: int, learn: np.ndarray | None = None,
            trace_learner: int | None = None, engine: str = "numpy") -> TrialRecords:
        """Run ``trials`` trials for every learner; ``learn[t]`` says whether trial t learns.

        ``engine`` (see :func:`select_engine`) picks the numpy loop below or its compiled twin;
        both give the same records, weights and random-stream positions, bit for bit.

        Learners are not synchronised on trials: each moves on to its next trial (its own
        limit, undo and learn flag) as soon as its current one ends, so the batch stays full
        until learners run out of trials. The per-learner state is kept compact (row i is
        learner ``live[i]``), so a step needs no gather/scatter by learner id.
        """
        n, dims = self.n, self.dims
        learn = np.ones(trials, dtype=bool) if learn is None else np.asarray(learn, dtype=bool)
        if learn.shape != (trials,):
            raise ValueError(f"learn must have one flag per trial ({trials}), got {learn.shape}")
        rec = TrialRecords.empty(n, trials, learn)
        if trials == 0:
            return rec
        self.last_engine = select_engine(engine, self, trace_learner)
        if self.last_engine == "compiled":
            from reach_rl_ros.learners import compiled

            compiled.run(self, trials, learn, rec)
            return rec
        env = self.env
        start = np.broadcast_to(env.start, (n, dims)).astype(float)
        start_hand, start_distance, _ = env.measure(start, env.hand(start))
        trials_of = TrialStepper(self.q, self.index, self.streams, self.action, self.learning,
                                 self.reward, self.limit_config, env.low, env.high,
                                 np.arange(n), start.copy(), start_distance.copy(),
                                 np.full(n, self.limit_config.initial, dtype=np.int64))
        hand = start_hand.copy()
        trial = np.zeros(n, dtype=np.int64)
        # A binary kernel's activity at the start posture never changes: look it up once.
        start_ids = (np.split(trials_of.active.ids, np.cumsum(trials_of.active.counts)[:-1])
                     if isinstance(self.index, (GridIndex, BruteForceIndex)) else None)
        trace: list[np.ndarray] = []
        if trace_learner is not None:
            trace.append(start[trace_learner].copy())
        feasible = getattr(env, "feasible", None)
        limit_punishment = getattr(env, "limit_punishment", None)
        always_learn = bool(learn.all())
        while trials_of.learners.size:
            live = trials_of.learners
            m = live.size
            new = trials_of.retry(trials_of.propose(), feasible)
            new_hand, new_distance, touched = env.measure(new, hand)
            learning_now = None if always_learn else learn.take(trial)
            _, ended = trials_of.observe(
                new, new_distance, touched,
                None if limit_punishment is None else limit_punishment(new), learning_now)
            hand = new_hand
            if trace_learner is not None and trace_learner in live:
                trace.append(new[np.flatnonzero(live == trace_learner)[0]].copy())
            if not np.count_nonzero(ended):
                continue
            trials_of.own_arrays()  # rows are about to be reset in place
            hand = hand.copy()
            keep = np.ones(m, dtype=bool)
            for row in np.flatnonzero(ended).tolist():
                b = int(live[row])
                t = int(trial[row])
                ok = bool(touched[row])
                rec.steps[b, t] = trials_of.steps[row]
                rec.reached[b, t] = ok
                rec.path_limit[b, t] = trials_of.limit[row]
                rec.returns[b, t] = trials_of.returns[row]
                rec.retries[b, t] = trials_of.retries[row]
                trials_of.limit[row] = trials_of.end_trial(row, ok, bool(learn[t]))
                if b == trace_learner:
                    rec.paths[t] = np.array(trace)
                    trace = [start[b].copy()]
                trial[row] = t + 1
                trials_of.restart_row(row, start[b], start_distance[b])
                hand[row] = start_hand[b]
                if t + 1 >= trials:
                    keep[row] = False
            restart = ended & keep
            parts = []
            if restart.any():
                where = np.flatnonzero(restart)
                if start_ids is None:
                    parts.append((where, self.index.active(live[where],
                                                           trials_of.state[where])))
                else:
                    ids = [start_ids[b] for b in live[where].tolist()]
                    counts = np.array([len(i) for i in ids], dtype=np.int64)
                    parts.append((where, ActiveSet(
                        rows=np.repeat(np.arange(where.size), counts),
                        ids=np.concatenate(ids), counts=counts)))
            carry = ~ended
            if carry.any():
                parts.append((np.flatnonzero(carry), trials_of.active.select(carry)))
            trials_of.active = ActiveSet.merge(parts, m)
            if not keep.all():
                trials_of.compact(keep)
                hand, trial = hand[keep], trial[keep]
        return rec

    def q_values_flat(self, active: ActiveSet) -> np.ndarray:
        """Q (n, 2·dims) with column 2j = increase, 2j + 1 = decrease of angle j."""
        return self.q.q_values_flat(active)

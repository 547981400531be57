"""The trial loop of the paper for a batch of independent learners, stepped in lock-step.

Each learner has its own kernel layout, weights, random stream and trial sequence; stepping
them together only shares the numpy calls, so a learner's run is identical whether it runs
alone or beside 49 others (tested). Per step, for every learner still running:

1. Q(s) from the active kernels (eq. 1), Δ (eq. 2), the normalised step (eq. 3) — or a random
   direction where Δ is all zero —, smoothing (eq. 4), motor noise, random retry at the borders;
2. the reward of the new posture, minus the constraint punishment;
3. eq. 5 on the four units along the executed directions, for all kernels active in s;
4. the path-length limit (eq. 7): a trial that reaches it fails, is undone, and the arm resets.
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config.components import (
    ENGINES,
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.actions import (
    NormalStreams,
    motor_noise,
    normalised_steps,
    retry_inside,
    smooth,
)
from reach_rl_ros.core.kernels import (
    ActiveSet,
    BruteForceIndex,
    GridIndex,
    KernelLayout,
    learner_streams,
    make_index,
)
from reach_rl_ros.core.learning import next_path_limit
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.core.rewards import constraint_punishment, step_reward, unit_rewards
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.learners.records import TrialRecords


def select_engine(requested: str, batch: LearnerBatch, trace_learner: int | None) -> str:
    """The engine that will run ``batch``: "numpy" or "compiled" (see ProtocolConfig.engine).

    "compiled" is an error, naming why, where numba is missing or the run is not supported;
    "auto" then quietly takes numpy.
    """
    if requested == "numpy":
        return "numpy"
    if requested not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {requested!r}")
    try:
        from reach_rl_ros.learners import compiled
    except ImportError as exc:
        if requested == "compiled":
            raise RuntimeError(f"engine 'compiled' needs numba ({exc}); install numba, or use "
                               "engine 'numpy' or 'auto'") from exc
        return "numpy"
    reason = compiled.unsupported(batch, trace_learner)
    if reason is None:
        return "compiled"
    if requested == "compiled":
        raise ValueError(f"{reason}; use engine 'numpy' or 'auto'")
    return "numpy"


class LearnerBatch:
    """B learners on one environment, each seeded on its own."""

    def __init__(self, env: Environment, seeds: list[int | tuple[int, ...]],
                 kernels: KernelConfig, action: ActionConfig, learning: LearningConfig,
                 reward: RewardConfig, path_limit: PathLimitConfig) -> None:
        self.env = env
        self.kernels_config = kernels
        self.action = action
        self.learning = learning
        self.reward = reward
        self.limit_config = path_limit
        self.n = len(seeds)
        self.dims = env.dims
        layout_rngs, step_rngs, fire_rngs = zip(*(learner_streams(seed) for seed in seeds))
        self.layouts = [KernelLayout.sample(kernels, self.dims, rng) for rng in layout_rngs]
        self.index = make_index(self.layouts, kernels, list(fire_rngs))
        self.q = QField(self.n, kernels.count, self.dims)
        self.streams = NormalStreams(list(step_rngs), self.dims)
        self._dim_columns = 2 * np.arange(self.dims)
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
        rec = TrialRecords(
            steps=np.zeros((n, trials), dtype=np.int64),
            reached=np.zeros((n, trials), dtype=bool),
            path_limit=np.zeros((n, trials), dtype=np.int64),
            returns=np.zeros((n, trials)),
            retries=np.zeros((n, trials), dtype=np.int64),
            learned=np.tile(learn, (n, 1)),
        )
        if trials == 0:
            return rec
        self.last_engine = select_engine(engine, self, trace_learner)
        if self.last_engine == "compiled":
            from reach_rl_ros.learners import compiled

            compiled.run(self, trials, learn, rec)
            return rec
        env, act, lrn, rew = self.env, self.action, self.learning, self.reward
        low, high = env.low, env.high
        start = np.broadcast_to(env.start, (n, dims)).astype(float)
        start_hand, start_distance, _ = env.measure(start, env.hand(start))
        # Row-wise (compact) state of the learners still running.
        live = np.arange(n)
        state = start.copy()
        hand = start_hand.copy()
        distance = start_distance.copy()
        origin_distance = start_distance.copy()
        previous_step = np.zeros((n, dims))
        steps = np.zeros(n, dtype=np.int64)
        ret = np.zeros(n)
        retries = np.zeros(n, dtype=np.int64)
        trial = np.zeros(n, dtype=np.int64)
        limit = np.full(n, self.limit_config.initial, dtype=np.int64)
        active = self.index.active(live, state)
        # A binary kernel's activity at the start posture never changes: look it up once.
        start_ids = (np.split(active.ids, np.cumsum(active.counts)[:-1])
                     if isinstance(self.index, (GridIndex, BruteForceIndex)) else None)
        trace: list[np.ndarray] = []
        if trace_learner is not None:
            trace.append(state[trace_learner].copy())
        c = act.smoothing
        step_length = act.step_length
        feasible = getattr(env, "feasible", None)
        limit_punishment = getattr(env, "limit_punishment", None)
        smooth_executed = act.smooth_with == "executed"
        mean_rule = lrn.update_rule == "mean"
        learning_rate, discount = lrn.learning_rate, lrn.discount
        always_learn = bool(learn.all())
        q_field, index, streams = self.q, self.index, self.streams
        while live.size:
            m = live.size
            q = q_field.q_values_flat(active)
            fallback, normals = streams.draw_pair(live)
            current, _ = normalised_steps(q[:, 0::2] - q[:, 1::2], step_length, fallback,
                                          active.counts)  # eqs. 2-3
            intended = smooth(current, previous_step, c)  # eq. 4
            noise = motor_noise(intended, normals, act)
            proposal = state + intended + noise
            if feasible is None and not (np.count_nonzero(proposal < low)
                                         or np.count_nonzero(proposal > high)):
                new, tries = proposal, None
            else:
                new, tries = retry_inside(state, proposal, low, high, live, streams,
                                          step_length, act.max_retries, feasible)
            executed = new - state
            previous_step = executed if smooth_executed else intended
            new_hand, new_distance, touched = env.measure(new, hand)
            r = step_reward(distance, new_distance, touched, origin_distance, rew)
            new_active = index.active(live, new)
            learning_now = None if always_learn else learn.take(trial)
            if learning_now is None or np.count_nonzero(learning_now):
                punishment = constraint_punishment(new, low, high, rew)
                if limit_punishment is not None:
                    punishment = np.maximum(punishment, limit_punishment(new)[:, None])
                r_units = unit_rewards(r, punishment, rew)
                decrease = executed < 0  # the unit that drove each angle
                columns = self._dim_columns + decrease
                targets = r_units
                # With γ = 0 the target r + 0·Q(s') is r itself, bit for bit, unless r is -0
                # (then the sign of Q(s') decides the zero's sign): skip Q(s') otherwise.
                if discount != 0.0 or np.count_nonzero((r_units == 0.0) & np.signbit(r_units)):
                    q_new = q_field.q_values_flat(new_active)
                    q_next = np.where(decrease, q_new[:, 1::2], q_new[:, 0::2])
                    if not lrn.bootstrap_at_touch:
                        q_next[touched] = 0.0
                    targets = r_units + discount * q_next
                reference = np.where(decrease, q[:, 1::2], q[:, 0::2]) if mean_rule else None
                q_field.update(active, columns, targets, learning_rate, reference,
                               None if learning_now is None or learning_now.all()
                               else learning_now)
            state = new
            hand = new_hand
            distance = new_distance
            steps += 1
            ret += r
            if tries is not None:
                retries += tries
            active = new_active
            if trace_learner is not None and trace_learner in live:
                trace.append(state[np.flatnonzero(live == trace_learner)[0]].copy())
            ended = touched | (steps >= limit)
            if not np.count_nonzero(ended):
                continue
            # Rows are about to be reset in place: own the arrays first.
            state, hand, distance = state.copy(), hand.copy(), distance.copy()
            previous_step = previous_step.copy()
            keep = np.ones(m, dtype=bool)
            for row in np.flatnonzero(ended).tolist():
                b = int(live[row])
                t = int(trial[row])
                ok = bool(touched[row])
                n_steps = int(steps[row])
                rec.steps[b, t] = n_steps
                rec.reached[b, t] = ok
                rec.path_limit[b, t] = limit[row]
                rec.returns[b, t] = ret[row]
                rec.retries[b, t] = retries[row]
                if learn[t]:
                    if ok or not self.limit_config.undo_failed:
                        q_field.commit(b)
                    else:
                        q_field.rollback(b)
                limit[row] = next_path_limit(int(limit[row]), ok, n_steps, self.limit_config)
                if b == trace_learner:
                    rec.paths[t] = np.array(trace)
                    trace = [start[b].copy()]
                trial[row] = t + 1
                steps[row] = 0
                ret[row] = 0.0
                retries[row] = 0
                state[row] = start[b]
                hand[row] = start_hand[b]
                distance[row] = start_distance[b]
                previous_step[row] = 0.0
                if t + 1 >= trials:
                    keep[row] = False
            restart = ended & keep
            parts = []
            if restart.any():
                where = np.flatnonzero(restart)
                if start_ids is None:
                    parts.append((where, index.active(live[where], state[where])))
                else:
                    ids = [start_ids[b] for b in live[where].tolist()]
                    counts = np.array([len(i) for i in ids], dtype=np.int64)
                    parts.append((where, ActiveSet(
                        rows=np.repeat(np.arange(where.size), counts),
                        ids=np.concatenate(ids), counts=counts)))
            carry = ~ended
            if carry.any():
                parts.append((np.flatnonzero(carry), active.select(carry)))
            active = ActiveSet.merge(parts, m)
            if not keep.all():
                live, active = live[keep], active.select(keep)
                state, hand, distance = state[keep], hand[keep], distance[keep]
                origin_distance, previous_step = origin_distance[keep], previous_step[keep]
                steps, ret, retries = steps[keep], ret[keep], retries[keep]
                trial, limit = trial[keep], limit[keep]
        return rec

    def q_values_flat(self, active: ActiveSet) -> np.ndarray:
        """Q (n, 2·dims) with column 2j = increase, 2j + 1 = decrease of angle j."""
        return self.q.q_values_flat(active)

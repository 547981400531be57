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

from dataclasses import dataclass, field

import numpy as np

from .actions import (
    NormalStreams,
    action_deltas,
    motor_noise,
    normalised_steps,
    retry_inside,
    smooth,
)
from .config import ActionConfig, KernelConfig, LearningConfig, PathLimitConfig, RewardConfig
from .envs.base import Environment
from .kernels import ActiveSet, KernelLayout, learner_streams, make_index
from .qfield import QField
from .rewards import constraint_punishment, step_reward, unit_rewards


def next_path_limit(limit: int, reached: bool, steps: int, config: PathLimitConfig) -> int:
    """Eq. 7: l(n+1) = 2.5·k(n) after a success, l(n) + 20 after a failure (or a fixed one)."""
    if config.fixed:
        return config.initial
    if reached:
        return max(1, int(np.ceil(config.success_factor * steps)))
    return limit + config.failure_increment


@dataclass
class TrialRecords:
    """Per learner and trial: steps taken, reached or not, the limit in force, the return
    (sum of the scalar step rewards, without the constraint punishment), retries, learning."""

    steps: np.ndarray
    reached: np.ndarray
    path_limit: np.ndarray
    returns: np.ndarray
    retries: np.ndarray
    learned: np.ndarray
    paths: dict[int, np.ndarray] = field(default_factory=dict)
    """Postures visited in each trial of the traced learner (trial → (steps + 1, dims))."""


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

    # -- the protocol -------------------------------------------------------------------------
    def run(self, trials: int, learn: np.ndarray | None = None,
            trace_learner: int | None = None) -> TrialRecords:
        """Run ``trials`` trials for every learner; ``learn[t]`` says whether trial t learns."""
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
        env, act, lrn, rew = self.env, self.action, self.learning, self.reward
        start = np.broadcast_to(env.start, (n, dims)).astype(float)
        start_hand, start_distance, _ = env.measure(start, env.hand(start))
        state = start.copy()
        hand = start_hand.copy()
        distance = start_distance.copy()
        previous_step = np.zeros((n, dims))
        steps = np.zeros(n, dtype=np.int64)
        ret = np.zeros(n)
        retries = np.zeros(n, dtype=np.int64)
        trial = np.zeros(n, dtype=np.int64)
        limit = np.full(n, self.limit_config.initial, dtype=np.int64)
        live = np.arange(n)
        active = self.index.active(live, state)
        trace: list[np.ndarray] = []
        if trace_learner is not None:
            trace.append(state[trace_learner].copy())
        c = act.smoothing
        feasible = getattr(env, "feasible", None)
        limit_punishment = getattr(env, "limit_punishment", None)
        smooth_executed = act.smooth_with == "executed"
        mean_rule = lrn.update_rule == "mean"
        while live.size:
            m = live.size
            s = state[live]
            q = self.q_values_flat(active)
            current, _ = normalised_steps(action_deltas(q.reshape(m, dims, 2)), act.step_length,
                                          self.streams.draw(live), active.counts)
            intended = smooth(current, previous_step[live], c)
            proposal = s + intended + motor_noise(intended, self.streams.draw(live), act)
            new, tries = retry_inside(s, proposal, env.low, env.high, live, self.streams,
                                      act.step_length, act.max_retries, feasible)
            executed = new - s
            previous_step[live] = executed if smooth_executed else intended
            new_hand, new_distance, touched = env.measure(new, hand[live])
            r = step_reward(distance[live], new_distance, touched, start_distance[live], rew)
            new_active = self.index.active(live, new)
            learning_now = learn[trial[live]]
            if learning_now.any():
                punishment = constraint_punishment(new, env.low, env.high, rew)
                if limit_punishment is not None:
                    punishment = np.maximum(punishment, limit_punishment(new)[:, None])
                r_units = unit_rewards(r, punishment, rew)
                columns = self._dim_columns + (executed < 0)  # the unit that drove each angle
                q_next = np.take_along_axis(self.q_values_flat(new_active), columns, axis=1)
                if not lrn.bootstrap_at_touch:
                    q_next[touched] = 0.0
                targets = r_units + lrn.discount * q_next
                reference = np.take_along_axis(q, columns, axis=1) if mean_rule else None
                self.q.update(active, columns, targets, lrn.learning_rate, reference,
                              None if learning_now.all() else learning_now)
            state[live] = new
            hand[live] = new_hand
            distance[live] = new_distance
            steps[live] += 1
            ret[live] += r
            retries[live] += tries
            active = new_active
            if trace_learner is not None and trace_learner in live:
                trace.append(state[trace_learner].copy())
            ended = touched | (steps[live] >= limit[live])
            if not ended.any():
                continue
            keep = np.ones(m, dtype=bool)
            for row in np.flatnonzero(ended):
                b = live[row]
                t = trial[b]
                ok = bool(touched[row])
                rec.steps[b, t] = steps[b]
                rec.reached[b, t] = ok
                rec.path_limit[b, t] = limit[b]
                rec.returns[b, t] = ret[b]
                rec.retries[b, t] = retries[b]
                if learn[t]:
                    if ok or not self.limit_config.undo_failed:
                        self.q.commit(b)
                    else:
                        self.q.rollback(b)
                limit[b] = next_path_limit(int(limit[b]), ok, int(steps[b]), self.limit_config)
                if b == trace_learner:
                    rec.paths[int(t)] = np.array(trace)
                    trace = [start[b].copy()]
                trial[b] += 1
                steps[b] = 0
                ret[b] = 0.0
                retries[b] = 0
                state[b] = start[b]
                hand[b] = start_hand[b]
                distance[b] = start_distance[b]
                previous_step[b] = 0.0
                if trial[b] >= trials:
                    keep[row] = False
            restart = ended & keep
            parts = []
            if restart.any():
                where = np.flatnonzero(restart)
                parts.append((where, self.index.active(live[where], state[live[where]])))
            carry = ~ended
            if carry.any():
                parts.append((np.flatnonzero(carry), active.select(carry)))
            active = ActiveSet.merge(parts, m)
            if not keep.all():
                live = live[keep]
                active = active.select(keep)
        return rec

    def q_values_flat(self, active: ActiveSet) -> np.ndarray:
        """Q (n, 2·dims) with column 2j = increase, 2j + 1 = decrease of angle j."""
        return self.q.q_values(active).reshape(active.counts.size, -1)

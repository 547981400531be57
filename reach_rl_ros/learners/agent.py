"""One learner stepped by events: the paper's trial for a robot that answers in its own time.

:class:`~reach_rl_ros.learners.batch.LearnerBatch` runs many learners in lock-step against an
environment it calls. A robot (the ROS learner node) works the other way round: the learner
proposes a posture, the arm moves there (or cannot), and a measurement comes back later.
:class:`ReachingAgent` is an adapter over the same trial, a
:class:`~reach_rl_ros.learners.batch.TrialStepper` of one learner, split at those points:

1. :meth:`begin_trial` with the measured start posture;
2. :meth:`propose` the next posture (eqs. 1–4, noise, a random retry at the box borders);
3. if the arm could not go there, :meth:`retry` (a random step from the same posture, as the
   paper does at its constraints); else
4. :meth:`observe` the posture reached, the hand's distance and whether it touched: the eq. 5
   update, and the end of the trial with the path-length limit and the undo of a failure.

A **coached** trial (``begin_trial(..., coach=CoachRule(...))``) executes a teacher's step
instead (:meth:`propose_coached`): the agent forms its own "virtual" step alongside and
:meth:`observe` learns from the difference of the two (the report's eqs. 8 and 9); coached
learning is never undone and leaves the path-length limit alone. :meth:`follow` is the
coaching experiment's variant, where a teacher agent moves the arm itself.

It draws its random numbers in the same order as the batch, so driving it against an
environment in-process (:func:`run_trials`) reproduces ``LearnerBatch`` exactly (tested);
that is what makes the ROS loop checkable against the experiments. Weights are kept per
target, so a new target starts learning without losing what was learned for the others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from reach_rl_ros.config import (
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.core.actions import NormalStreams, action_deltas, normalised_steps
from reach_rl_ros.core.kernels import GaussianIndex, KernelLayout, learner_streams, make_index
from reach_rl_ros.core.learning import flip_negative
from reach_rl_ros.core.qfield import QField
from reach_rl_ros.core.rewards import resolve_reward
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.learners.batch import TrialStepper, load_compiled
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.learners.target_memory import TargetMemory, TargetRecord, layout_digest
from reach_rl_ros.learners.weights import WeightsFile, read_weights, write_weights

LEARNER = np.array([0])
"""The agent's learner id in its batch of one."""


def agent_engine(requested: str, layout: KernelLayout, kernels: KernelConfig) -> str:
    """The engine an agent's index and Q field run on, "numpy" or "compiled" (the trial
    loop's own compiled active set, eq. 1 and eq. 5: same sets, same sums, same writes).

    Why: a step on numpy costs ~150 µs of call overhead in the lookup and update alone,
    whatever the layout's size. "compiled" is an error, naming why, where numba is missing
    or the layout is not supported (gaussian kernels, not 4-D); "auto" then takes numpy.
    """
    if requested == "numpy":
        return "numpy"
    compiled = load_compiled(requested)
    if compiled is None:
        return "numpy"
    reason = compiled.layout_unsupported([layout], kernels)
    if reason is None:
        return "compiled"
    if requested == "compiled":
        raise ValueError(f"{reason}; use engine 'numpy' or 'auto'")
    return "numpy"


class ReachingAgent:
    """A single learner with its own kernel layout, weights and random stream.

    ``max_targets`` bounds the targets whose weights stay in memory (the current one
    included); the least recently used others are written to ``weights_dir``/evicted and come
    back when their target does (:class:`~reach_rl_ros.learners.target_memory.TargetMemory`).
    Without ``weights_dir`` every target stays in memory. ``warn`` hears of evictions that
    failed (the target then stays in memory). ``layout`` replaces the layout the seed would
    draw (and ``kernels.count`` with its count): a slice of a field over posture and target
    (:mod:`~reach_rl_ros.learners.target_field`). ``engine`` runs the index and Q field
    compiled (:func:`agent_engine`); the agent's results are the same, bit for bit.
    """

    def __init__(self, seed: int | tuple[int, ...], dims: int, kernels: KernelConfig,
                 action: ActionConfig, learning: LearningConfig, reward: RewardConfig,
                 path_limit: PathLimitConfig, low: np.ndarray | None = None,
                 high: np.ndarray | None = None, *, max_targets: int | None = None,
                 weights_dir: str | Path | None = None,
                 warn: Callable[[str], None] | None = None,
                 touch_distance: float | None = None,
                 layout: KernelLayout | None = None, engine: str = "numpy") -> None:
        self.seed = seed
        self.touch_distance = touch_distance
        """Hand–target distance at which touching begins (the target radius), for the rewards
        that depend on it (C1; core.rewards.resolve_reward); None: unknown."""
        self.dims = dims
        self.kernels = kernels
        self.action = action
        self.learning = learning
        self.reward = reward  # resolved for the target radius (the property below)
        self.limit_config = path_limit
        self.low = np.zeros(dims) if low is None else np.asarray(low, dtype=float)
        self.high = (np.full(dims, kernels.space_size) if high is None
                     else np.asarray(high, dtype=float))
        layout_rng, step_rng, fire_rng = learner_streams(seed)
        if layout is None:
            self.layout = KernelLayout.sample(kernels, dims, layout_rng)
        else:  # a given layout (a slice of a field over posture and target): its own count
            if layout.dims != dims or layout.count < 1:
                raise ValueError(f"layout must have {dims} dimensions and a kernel, got "
                                 f"{layout.count} kernels in {layout.dims}")
            self.layout = layout
            self.kernels = kernels = dataclasses.replace(kernels, count=layout.count)
        self.engine = agent_engine(engine, self.layout, kernels)
        """The engine the index and Q field run on: "numpy" or "compiled"."""
        if self.engine == "compiled":
            from reach_rl_ros.learners import compiled

            self.index = compiled.LayoutIndex([self.layout], kernels)
            self.q = compiled.LayoutQField(1, kernels.count, dims)
        else:
            self.index = make_index([self.layout], kernels, [fire_rng])
            self.q = QField(1, kernels.count, dims)
        self.streams = NormalStreams([step_rng], dims)
        self.path_limit = path_limit.initial
        self.trial = 0
        self.target: str = "default"
        if max_targets is not None and (isinstance(max_targets, bool) or max_targets < 1):
            raise ValueError(f"max_targets must be at least 1, got {max_targets!r}")
        self.max_targets = max_targets
        self.weights_dir = None if weights_dir is None else Path(weights_dir).expanduser()
        self._warn = warn or (lambda text: None)
        self._memory = self._new_memory()
        self._trial: TrialStepper | None = None
        self._pending: np.ndarray | None = None
        self._coach: CoachRule | None = None
        self._learn = True
        self._phase = "learn"

    @property
    def reward(self) -> RewardConfig:
        """The reward configuration steps are rewarded with, resolved for ``touch_distance``
        (C1's slope follows the target radius; C2 is C): set it with any structure, and one
        the agent cannot compute (C1 without a radius) is a ValueError when set, not at a
        step."""
        return self._reward

    @reward.setter
    def reward(self, config: RewardConfig) -> None:
        self._reward = resolve_reward(config, self.touch_distance)

    # -- trials ------------------------------------------------------------------------------
    @property
    def in_trial(self) -> bool:
        return self._trial is not None

    @property
    def coached(self) -> bool:
        """Whether the running trial is coached."""
        return self._trial is not None and self._coach is not None

    @property
    def steps(self) -> int:
        """Steps taken in the running trial (0 when none runs)."""
        return 0 if self._trial is None else int(self._trial.steps[0])

    @property
    def retries(self) -> int:
        """Random retries in the running trial (0 when none runs): steps the arm refused."""
        return 0 if self._trial is None else int(self._trial.retries[0])

    def begin_trial(self, state: np.ndarray, distance: float, learn: bool = True,
                    phase: str = "train", coach: CoachRule | None = None,
                    step_limit: int | None = None) -> None:
        """Start a trial at the measured posture (units) with the hand ``distance`` away.

        With ``coach`` the trial is coached (steps from :meth:`propose_coached`); it ends at
        the touch or after ``step_limit`` steps (default: the path-length limit).
        """
        if step_limit is not None and (isinstance(step_limit, bool) or int(step_limit) < 1):
            raise ValueError(f"step_limit must be a positive number of steps, got {step_limit!r}")
        s = self._check_state(state)
        limit = self.path_limit if step_limit is None else int(step_limit)
        self._trial = TrialStepper(self.q, self.index, self.streams, self.action,
                                   self.learning, self.reward, self.limit_config, self.low,
                                   self.high, LEARNER, s, np.array([float(distance)]),
                                   np.array([limit], dtype=np.int64))
        self._learn = bool(learn)
        self._phase = phase
        self._coach = coach
        self._pending = None

    def propose(self) -> np.ndarray:
        """The next posture to move to (units), inside the box [low, high]."""
        trial = self._require_trial()
        self._sync_configs(trial)
        self._pending = trial.retry(trial.propose())
        return self._pending[0].copy()

    def intend(self) -> np.ndarray:
        """The step the agent means to take (dims,; units): eqs. 1–4 without the motor noise
        and the retry, for an environment that adds both itself (a Gymnasium env). Then
        :meth:`observe` the posture the environment reached."""
        trial = self._require_trial()
        self._sync_configs(trial)
        step = trial.intend()
        self._pending = trial.state + step
        return step[0].copy()

    def propose_coached(self, teacher_step: np.ndarray) -> np.ndarray:
        """The posture the teacher's step leads to (units), inside the box.

        ``teacher_step`` (dims,) is the teacher's normalised step (eq. 3, units). It is
        executed like one of the agent's own: smoothed with the previous executed step (eq. 4),
        with motor noise and a random retry at the borders. The agent's virtual step is formed
        from its own Q values, smoothed with its previous virtual step and not executed.
        """
        trial = self._require_trial()
        if self._coach is None:
            raise RuntimeError("propose_coached() needs a coached trial: begin_trial(coach=...)")
        step = self._check_step(teacher_step)
        self._sync_configs(trial)
        self._pending = trial.retry(trial.propose(teacher_step=step[None]))
        return self._pending[0].copy()

    def follow(self, teacher_step: np.ndarray, state: np.ndarray, distance: float,
               touched: bool) -> None:
        """A coached step the agent did not execute: a teacher moved the arm to ``state``
        (the hand ``distance`` away) with its final step ``teacher_step`` (dims,). The agent
        forms its virtual step and learns from the difference (eqs. 8, 9), as in the report's
        coaching experiment; the teacher's trial decides when the trial ends."""
        trial = self._require_trial()
        if self._coach is None:
            raise RuntimeError("follow() needs a coached trial: begin_trial(coach=...)")
        step = self._check_step(teacher_step)
        self._sync_configs(trial)
        trial.virtual_step(step[None])
        new = self._check_state(state)
        trial.observe(new, np.array([float(distance)]), np.array([bool(touched)]),
                      learning_now=None if self._learn else np.zeros(1, dtype=bool),
                      coach=self._coach)

    def release_coach(self, flip: bool = True) -> None:
        """End coaching in the middle of the running trial, between two steps: the learner
        goes on alone from where the coach left it (the ordinary rule, to the touch or the
        path-length limit), for a coach that cannot lead further. The coached learning so
        far is kept (with ``flip`` turned positive, as at the report's release); the rest is
        an ordinary trial's, kept or undone at its end, which sets the next limit (eq. 7)."""
        trial = self._require_trial()
        if self._coach is None:
            raise RuntimeError("release_coach() needs a coached trial: begin_trial(coach=...)")
        if self._pending is not None:
            raise RuntimeError("release_coach() comes between steps: observe() the proposal")
        if flip:  # setting the weights commits them
            self.q.set_learner_weights(0, flip_negative(self.q.learner_weights(0)))
        else:
            self.q.commit(0)
        self._coach = None
        trial.limit[0] = self.path_limit  # a coached step_limit no longer holds

    def intended_step(self) -> np.ndarray:
        """Δ_final of the last proposal (1, dims): the smoothed step before noise and retry
        (what a coach's movement signal is compared with)."""
        if self._pending is None or self._trial is None:
            raise RuntimeError("intended_step() needs a proposal: call propose() first")
        return self._trial.intended.copy()

    def retry(self) -> np.ndarray:
        """The arm could not reach the proposal: a random step from the same posture instead
        (it stays put once ``max_retries`` are used up)."""
        trial = self._require_trial()
        if self._pending is None:
            raise RuntimeError("retry() needs a proposal: call propose() first")
        self._pending = trial.retry_refused()
        return self._pending[0].copy()

    def observe(self, state: np.ndarray, distance: float, touched: bool,
                punishment: float = 0.0,
                rewards: tuple[float, np.ndarray] | None = None) -> TrialResult | None:
        """The posture reached after the last proposal, its hand distance and touch.

        ``punishment`` is an extra constraint punishment shared by all units (e.g. a robot's
        joint-limit proximity). ``rewards`` (the step reward and the reward of each angle's
        units, (dims,)) replace the agent's own reward configuration when an environment owns
        the reward. Returns the trial's result when this step ended it.
        """
        trial = self._require_trial()
        if self._pending is None:
            raise RuntimeError("observe() needs a proposal: call propose() first")
        new = self._check_state(state)
        if not np.isfinite(distance):
            raise ValueError(f"distance must be finite, got {distance!r}")
        given = None
        if rewards is not None:
            units = np.asarray(rewards[1], dtype=float).reshape(1, -1)
            if units.shape != (1, self.dims) or not (np.all(np.isfinite(units))
                                                     and np.isfinite(rewards[0])):
                raise ValueError(f"rewards must be a finite step reward and {self.dims} finite "
                                 f"unit rewards, got {rewards!r}")
            given = (np.array([float(rewards[0])]), units)
        self._sync_configs(trial)
        _, ended = trial.observe(
            new, np.array([float(distance)]), np.array([bool(touched)]),
            extra_punishment=np.array([float(punishment)]) if punishment else None,
            learning_now=None if self._learn else np.zeros(1, dtype=bool), coach=self._coach,
            rewards=given)
        self._pending = None
        if ended[0]:
            return self.end_trial(bool(touched))
        return None

    def abort_trial(self) -> TrialResult | None:
        """End the running trial as a failure (e.g. the target changed); its learning undone
        (kept, if coached)."""
        if self._trial is None:
            return None
        return self.end_trial(False)

    def end_trial(self, reached: bool) -> TrialResult:
        """End the running trial: an ordinary one is kept or undone and sets the next limit
        (eq. 7); coached learning is always kept and leaves the limit alone."""
        trial = self._require_trial()
        limit = int(trial.limit[0])
        if self._coach is not None:
            self.q.commit(0)
        else:
            self.path_limit = trial.end_trial(0, reached, self._learn)
        result = TrialResult(trial=self.trial + 1, phase=self._phase, steps=int(trial.steps[0]),
                             reached=reached, path_limit=limit, retries=int(trial.retries[0]),
                             returns=float(trial.returns[0]))
        self.trial += 1
        self._trial = None
        self._pending = None
        return result

    def switch_target(self, key: str) -> TrialResult | None:
        """Learn for another target: this one's weights and limit are kept for later."""
        aborted = self.abort_trial()
        if key == self.target:
            return aborted
        self._memory.put(self.target, TargetRecord(self.q.learner_weights(0), self.path_limit,
                                                   self.trial))
        remembered = self._memory.pop(key)
        if remembered is None:
            self.q.set_learner_weights(0, np.zeros((self.kernels.count, self.dims, 2)))
            self.path_limit = self.limit_config.initial
        else:
            self.q.set_learner_weights(0, remembered.weights)
            self.path_limit = remembered.path_limit
        self.target = key
        return aborted

    @property
    def targets(self) -> list[str]:
        """Every target known, in memory or evicted."""
        return sorted({self.target, *self._memory.keys()})

    @property
    def targets_in_memory(self) -> int:
        """Targets whose weights are in memory now (the current one included)."""
        return self._memory.in_memory + (self.target not in self._memory)

    def set_max_targets(self, max_targets: int | None) -> None:
        """A new bound on the targets in memory; extra ones are evicted at once."""
        if max_targets is not None and (isinstance(max_targets, bool) or max_targets < 1):
            raise ValueError(f"max_targets must be at least 1, got {max_targets!r}")
        self.max_targets = max_targets
        self._memory.capacity = None if max_targets is None else max_targets - 1
        self._memory.trim()

    def close(self) -> None:
        """Remove the files of evicted targets (save first to keep them)."""
        self._memory.clear()

    def _new_memory(self) -> TargetMemory:
        capacity = None if self.max_targets is None else self.max_targets - 1
        return TargetMemory((self.kernels.count, self.dims, 2),
                            layout_digest(self.layout.centers, self.layout.radii), capacity,
                            self.weights_dir, self._warn)

    def reset(self) -> None:
        """Forget everything learned, for every target (the layout and stream stay)."""
        self.abort_trial()
        self.q.set_learner_weights(0, np.zeros((self.kernels.count, self.dims, 2)))
        self._memory.clear()
        self.path_limit = self.limit_config.initial
        self.trial = 0

    def weights(self) -> np.ndarray:
        return self.q.learner_weights(0)

    def policy_step(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The learned step at each of ``states`` (n, dims; units): eqs. 1–3 from the current
        target's weights, with no noise, no smoothing, no retry and no learning.

        Returns the steps (n, dims; units, ``action.step_length`` long) and which rows have
        one: where Δ is all zero (nothing learned there, or no kernel active) the agent would
        explore at random, and the row is zero and False. Pure: it draws nothing from the
        agent's random streams and changes neither its weights nor a running trial. Gaussian
        kernels use their firing probabilities as weights (the expected activation) instead of
        a random draw of which kernels fire.
        """
        s = np.atleast_2d(np.asarray(states, dtype=float))
        if s.ndim != 2 or s.shape[1] != self.dims:
            raise ValueError(f"states must be (n, {self.dims}), got shape {s.shape}")
        n = s.shape[0]
        q = np.zeros((n, 2 * self.dims))
        counts = np.zeros(n, dtype=np.int64)
        if isinstance(self.index, GaussianIndex):
            p = self.index.probabilities(np.zeros(n, dtype=np.int64), s)
            mass = p.sum(axis=1)
            counts = (mass > 0).astype(np.int64)
            q = (p @ self.q.weights[: self.kernels.count]) / np.maximum(mass, 1e-300)[:, None]
        else:
            for row in range(n):  # one state per call: the index takes a learner once per call
                active = self.index.active(LEARNER, s[row][None])
                q[row] = self.q.q_values_flat(active)[0]
                counts[row] = active.counts[0]
        steps, explore = normalised_steps(action_deltas(q), self.action.step_length,
                                          np.ones((n, self.dims)), counts)
        steps[explore] = 0.0
        return steps, ~explore

    def flip_negative_weights(self) -> None:
        """Leave coaching as the report does (:func:`flip_negative`); a running trial is
        abandoned first (and undone unless coached)."""
        self.abort_trial()
        self.q.set_learner_weights(0, flip_negative(self.q.learner_weights(0)))

    def save(self, path: str | Path) -> None:
        """Write layout, weights of every target (in memory or evicted) and the trial state
        to an .npz file (the weights as of the last finished trial: a running trial may still
        be undone).

        The file is written beside the destination and renamed, so a crash while saving
        never leaves a half-written weights file in place of a good one; the targets are
        streamed one at a time, so an evicted target is read back only while it is written.
        """
        current = TargetRecord(self.q.committed_weights(0), self.path_limit,
                               self.trial)  # a running trial's changes excluded
        memory = self._memory
        keys = sorted({self.target, *memory.keys()})
        counts = {k: (current.path_limit, current.trials) if k == self.target
                  else memory.counts(k) for k in keys}

        def blocks() -> Iterator[np.ndarray]:
            for k in keys:  # an evicted target is read back only while it is written
                yield current.weights if k == self.target else memory.get(k).weights

        meta = {
            "dims": self.dims,
            "kernels": dataclasses.asdict(self.kernels),
            "current_target": self.target,
            "targets": keys,
            "path_limits": [int(counts[k][0]) for k in keys],
            "trials": [int(counts[k][1]) for k in keys],
        }
        write_weights(path, meta, self.layout.centers, self.layout.radii, blocks(),
                      count=len(keys))

    def check_fits(self, data: WeightsFile) -> None:
        """ValueError unless the (checked) file's kernels are this learner's: dimensions,
        kernel count, kernel configuration and the layout itself."""
        source, meta = data.path, data.meta
        if meta["dims"] != self.dims or meta["kernels"]["count"] != self.kernels.count:
            raise ValueError(f"{source}: weights for {meta['kernels']['count']} kernels in "
                             f"{meta['dims']} dimensions do not fit this learner "
                             f"({self.kernels.count} kernels, {self.dims} dimensions)")
        if data.kernel_config() != self.kernels:
            raise ValueError(f"{source}: meta.kernels: its kernel configuration "
                             f"{meta['kernels']} differs from this learner's "
                             f"{dataclasses.asdict(self.kernels)} (the layout differs)")
        if not (np.array_equal(data.centers, self.layout.centers)
                and np.array_equal(data.radii, self.layout.radii)):
            raise ValueError(f"{source}: centers/radii: its kernel layout differs from this "
                             "learner's (another seed or kernel configuration)")

    def load(self, path: str | Path) -> None:
        """Read a file written by :meth:`save`, checked whole first; on any failure
        (ValueError naming the file and the field, or OSError) nothing changes, a running
        trial included. On success a running trial is abandoned (undone) and every target of
        the file replaces what was known."""
        data = read_weights(path)
        self.check_fits(data)
        keys, limits, trials = data.targets, data.path_limits, data.trials
        current = data.meta["current_target"]
        memory = self._new_memory()
        try:
            for i, k in enumerate(keys):
                if k != current:
                    memory.put(k, TargetRecord(data.weights[i].copy(), limits[i], trials[i]))
        except BaseException:
            memory.clear()
            raise
        chosen = keys.index(current)
        # from here on nothing can fail: the state is replaced as a whole
        self.abort_trial()
        old, self._memory = self._memory, memory
        old.clear()
        self.q.set_learner_weights(0, data.weights[chosen].copy())
        self.path_limit, self.trial, self.target = limits[chosen], trials[chosen], current

    # -- helpers -----------------------------------------------------------------------------
    def _require_trial(self) -> TrialStepper:
        if self._trial is None:
            raise RuntimeError("no trial is running: call begin_trial() first")
        return self._trial

    def _sync_configs(self, trial: TrialStepper) -> None:
        """Parameters may change during a trial (a node's live tuning): the next step uses
        them."""
        trial.action, trial.learning, trial.reward = self.action, self.learning, self.reward
        trial.limit_config = self.limit_config

    def _check_step(self, teacher_step: np.ndarray) -> np.ndarray:
        step = np.asarray(teacher_step, dtype=float).reshape(-1)
        if step.shape != (self.dims,) or not np.all(np.isfinite(step)):
            raise ValueError(f"a teacher step is {self.dims} finite values, got {teacher_step!r}")
        return step

    def _check_state(self, state: np.ndarray) -> np.ndarray:
        s = np.asarray(state, dtype=float).reshape(-1)
        if s.shape != (self.dims,):
            raise ValueError(f"a posture has {self.dims} values, got {s.shape[0]}")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"posture values must be finite, got {s}")
        return s[None, :]


StepWatcher = Callable[[np.ndarray, np.ndarray, float, bool], None]
"""Told of every step before the agent learns from it: (the agent's final step Δ_final,
the posture reached, the hand's distance there, touched)."""


def run_trials(agent: ReachingAgent, env: Environment, trials: int,
               learn: np.ndarray | None = None, phase: str = "train",
               watcher: StepWatcher | None = None) -> list[TrialResult]:
    """Drive the agent against an environment in-process, as a robot would (the reference the
    ROS loop is checked and benchmarked against). ``watcher`` sees each step as it is taken
    (a coached learner following the agent as its teacher)."""
    learn = np.ones(trials, dtype=bool) if learn is None else np.asarray(learn, dtype=bool)
    start = np.asarray(env.start, dtype=float)[None]
    start_hand, start_distance, _ = env.measure(start, env.hand(start))
    results: list[TrialResult] = []
    for t in range(trials):
        agent.begin_trial(start[0], float(start_distance[0]), learn=bool(learn[t]), phase=phase)
        hand = start_hand
        state = start
        while True:
            result, state, hand = take_step(agent, env, agent.propose()[None], state, hand,
                                            watcher)
            if result is not None:
                results.append(result)
                break
    return results


def take_step(agent: ReachingAgent, env: Environment, proposal: np.ndarray,
              state: np.ndarray, hand: np.ndarray, watcher: StepWatcher | None = None
              ) -> tuple[TrialResult | None, np.ndarray, np.ndarray]:
    """One step of an in-process trial from ``state`` (1, dims; the hand at ``hand``) to the
    agent's ``proposal`` (1, dims): random retries while the environment refuses it, then the
    measurement and the agent's learning. Returns the trial's result if the step ended it,
    and the posture and hand reached (what every in-process driver shares)."""
    feasible = getattr(env, "feasible", None)
    limit_punishment = getattr(env, "limit_punishment", None)
    while feasible is not None and not feasible(proposal, state)[0]:
        proposal = agent.retry()[None]
    new_hand, distance, touched = env.measure(proposal, hand)
    if watcher is not None:
        watcher(agent.intended_step()[0], proposal[0], float(distance[0]), bool(touched[0]))
    extra = float(limit_punishment(proposal)[0]) if limit_punishment else 0.0
    result = agent.observe(proposal[0], float(distance[0]), bool(touched[0]), extra)
    return result, proposal, new_hand


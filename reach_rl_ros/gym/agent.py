"""The paper's kernel learner as an agent for the Gymnasium envs, in the spirit of SB3's API:
``KernelAgent(env, seed=s).learn(env, episodes)``, then ``agent.predict(obs)``.

It is :class:`~reach_rl_ros.learners.agent.ReachingAgent` (the one trial stepper the
experiments and the ROS learner use) driven by Gymnasium's loop: each step the agent forms
its step from its Q values and smooths it (eqs. 1–4, :meth:`ReachingAgent.intend`), the env
adds the motor noise and the retry and pays the reward, and the agent learns from the
posture reached and the env's per-angle rewards (``info["unit_rewards"]``, eq. 5). It ends an
episode itself at its variable path-length limit (eq. 7), where a failed trial's learning is
undone, and starts the next one with ``env.reset()``.

With ``paper_stream=True`` the agent hands its step stream to the env
(:meth:`~reach_rl_ros.gym.envs.ReachEnv.share_motor_stream`), so the noise comes from the
learner's stream as in the paper's protocol and a run is exactly repeat ``i`` of
``reach-rl experiment --seed s`` for ``seed=(s, i)`` (tested); by default the env's own
``np_random`` draws the noise, which is the same task with other random numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.core.actions import smooth
from reach_rl_ros.gym.envs import ReachEnv
from reach_rl_ros.learners.agent import ReachingAgent
from reach_rl_ros.learners.records import TrialResult

EpisodeCallback = Callable[[TrialResult], None]
"""Told of every finished episode (trial)."""


def reach_env(env: gymnasium.Env) -> ReachEnv:
    """The project's env under any wrappers (the agent needs its action scale and info)."""
    inner = env.unwrapped
    if not isinstance(inner, ReachEnv):
        raise TypeError(f"KernelAgent runs on the reach_rl_ros envs, got {type(inner).__name__}")
    return inner


class KernelAgent:
    """One kernel learner (its own layout, weights and random streams) for a reach env.

    ``config`` supplies the learner's sections (kernels, action smoothing and step length,
    learning, path limit); by default the env's own task config, so the learner's step
    length is the env's. ``seed`` is the learner's seed, as ``(seed, repeat)`` in an
    experiment.
    """

    def __init__(self, env: gymnasium.Env, config: ExperimentConfig | None = None,
                 seed: int | tuple[int, ...] = 0, paper_stream: bool = False) -> None:
        inner = reach_env(env)
        self.config = inner.config.experiment if config is None else config
        if self.config.action.step_length > inner.max_step:
            raise ValueError(f"the learner's step ({self.config.action.step_length:g} units) "
                             f"is longer than the env's longest step ({inner.max_step:g})")
        self.paper_stream = paper_stream
        c = self.config
        self.learner = ReachingAgent(seed, inner.dims, c.kernels, c.action, c.learning,
                                     c.reward, c.path_limit, inner.low, inner.high,
                                     touch_distance=getattr(inner.task, "radius", None))
        self.action_scale = inner.action_scale
        self.explore_rng = np.random.default_rng(
            np.random.SeedSequence(seed, spawn_key=(3,)))
        """predict(deterministic=False)'s random directions: a stream of its own, so
        predicting never changes what the learner draws."""

    # -- learning --------------------------------------------------------------------------
    def learn(self, env: gymnasium.Env, episodes: int, learn: np.ndarray | None = None,
              seed: int | None = None, callback: EpisodeCallback | None = None
              ) -> list[TrialResult]:
        """Run ``episodes`` episodes (trials), learning in those where ``learn`` is true (all
        by default); ``seed`` goes to the first ``env.reset``. Returns every trial's result."""
        if isinstance(episodes, bool) or int(episodes) < 0:
            raise ValueError(f"episodes must be a count, got {episodes!r}")
        flags = (np.ones(episodes, dtype=bool) if learn is None
                 else np.asarray(learn, dtype=bool))
        if flags.shape != (episodes,):
            raise ValueError(f"learn must have one flag per episode ({episodes}), got "
                             f"{flags.shape}")
        inner = reach_env(env)
        if self.paper_stream:
            inner.share_motor_stream(self.learner.streams)
        results = []
        for t in range(episodes):
            obs, info = env.reset(seed=seed if t == 0 else None)
            results.append(self._episode(env, obs, info, bool(flags[t])))
            if callback is not None:
                callback(results[-1])
        return results

    def _episode(self, env: gymnasium.Env, obs: np.ndarray, info: dict[str, Any],
                 learn: bool) -> TrialResult:
        agent = self.learner
        agent.begin_trial(obs, info["distance"], learn=learn)
        while True:
            action = agent.intend() / self.action_scale  # a power of two: exact
            obs, _, terminated, truncated, info = env.step(action)
            result = agent.observe(obs, info["distance"], info["touched"],
                                   rewards=(info["step_reward"], info["unit_rewards"]))
            if result is not None:
                return result
            if terminated or truncated:  # the env's time limit before the learner's own
                return agent.end_trial(bool(info["touched"]))

    # -- acting ----------------------------------------------------------------------------
    def predict(self, observation: np.ndarray, state: np.ndarray | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
        """The action for ``observation`` (a posture, or a batch of them) and the next state,
        as SB3's recurrent policies return theirs.

        The learned step (eqs. 1–3, no learning), smoothed (eq. 4) with the previous step as
        the learner smooths: the state is the posture the last step was taken from and that
        step, (2·dims,), so the next call knows the step executed (None or ``episode_start``:
        from rest). Where nothing is learned the learner explores: a random direction, or
        with ``deterministic=True`` no step of its own.

        This is the learner *frozen*. The paper's learner goes on learning in its test trials
        (``protocol.learn_during_test``), and with μ = 1, γ = 0 its frozen policy reaches far
        less often (docs/RESULTS.md, "The kernel learner in Gymnasium"): to evaluate it as the
        paper does, run :meth:`learn` on.
        """
        obs = np.asarray(observation, dtype=float)
        batch = np.atleast_2d(obs)
        dims = batch.shape[1]
        own, known = self.learner.policy_step(batch)
        if not deterministic and not known.all():
            random = self.explore_rng.standard_normal((int((~known).sum()), dims))
            random /= np.maximum(np.linalg.norm(random, axis=1, keepdims=True), 1e-300)
            own[~known] = self.config.action.step_length * random
        previous = np.zeros_like(own)
        if state is not None:
            before = np.atleast_2d(np.asarray(state, dtype=float))
            previous = (batch - before[:, :dims] if self.config.action.smooth_with == "executed"
                        else before[:, dims:].copy())
            if episode_start is not None:
                previous[np.atleast_1d(np.asarray(episode_start, dtype=bool))] = 0.0
        step = smooth(own, previous, self.config.action.smoothing)  # eq. 4
        actions = step / self.action_scale
        next_state = np.concatenate([batch, step], axis=1)
        if obs.ndim == 1:
            return actions[0], next_state[0]
        return actions, next_state

    # -- weights ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the learner's layout and weights (:meth:`ReachingAgent.save`)."""
        self.learner.save(path)

    def load(self, path: str | Path) -> None:
        """Read weights written by :meth:`save` for a learner of the same seed and kernels."""
        self.learner.load(path)

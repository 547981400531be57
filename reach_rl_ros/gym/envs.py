"""The project's reaching tasks as Gymnasium environments: adapters over the experiments' own
environments (:mod:`reach_rl_ros.envs`), built by the same ``make_env``.

What the env owns, and what the agent does. The environment is the arm and the task: the
posture, the hand and the target, the **motor noise** (about ``action.noise_fraction`` of the
step, :func:`~reach_rl_ros.core.actions.motor_noise`), the **retry at the borders** (a move that
leaves the box, or that the ARMAR-III arm cannot realise, is replaced by random steps of the
step length, :func:`~reach_rl_ros.core.actions.retry_inside`), the touch that ends an episode
and the reward. The agent chooses the step: the paper's learner forms it from its Q values
and smooths it with its previous step (eqs. 1–4), which is the agent's business, as is the
variable path-length limit of eq. 7 (it ends its own episodes; the registered envs truncate at
1000 steps, the protocol's first-trial limit).

Spaces (``dims`` = 4 for the arms, 2 for the arena):

* **observation**: the posture in kernel units, ``Box(low, high, (dims,), float64)``: 0–10000
  per angle (paper arm: 0–360°; ARMAR-III: each arm parameter's configured degree range;
  arena: the position). The target is fixed per env, so the posture is the whole state.
  Deep learners want it rescaled (``gymnasium.wrappers.RescaleObservation``).
* **action**: the step, ``Box(-1, 1, (dims,), float64)``, times :attr:`ReachEnv.action_scale`
  kernel units, shortened to ``max_step_lengths`` step lengths if longer. The scale is the
  power of two at or above that length (512 units for step 400), so a step in units divides
  into an action and back without rounding: the kernel learner's runs stay exact.

Reward (``ReachEnvConfig.reward``): ``paper``, the configured structure A–E
(:func:`~reach_rl_ros.core.rewards.step_reward`) minus the constraint punishment: the scalar
reward is that of the most punished angle's units (r − max_j p_j), and ``info["unit_rewards"]``
(dims,) holds each angle's own, which is what the paper's units learn from; ``dense``, minus the
hand's distance to the target centre every step and ``touch_reward`` at the touch, without
the constraint punishment. ``info`` also has ``distance``, ``touched`` (= ``is_success``),
``hand`` (3,), ``step_reward`` (the reward before the punishment) and ``retries``.

Seeding follows Gymnasium: the noise and the retries come from ``self.np_random``, seeded by
``reset(seed=...)``. The one exception is deliberate: :meth:`ReachEnv.share_motor_stream` lets
an agent whose exploration and motor noise are one random stream, as in the paper's protocol,
hand that stream to the env (:class:`~reach_rl_ros.gym.agent.KernelAgent` does with
``paper_stream=True``, which reproduces ``reach-rl experiment`` run for run).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from reach_rl_ros.config import ConfigError, ExperimentConfig
from reach_rl_ros.config.gym_env import ReachEnvConfig
from reach_rl_ros.core.actions import NormalStreams, motor_noise, retry_inside
from reach_rl_ros.core.rewards import punished_rewards, resolve_reward, step_reward
from reach_rl_ros.experiments.protocol import make_env

ENV_ROW = np.array([0])
"""The env's single arm, as a row of the core's batch functions."""


class ReachEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One of the project's reaching tasks behind Gymnasium's API (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    ARM: ClassVar[str] = "paper-arm"
    """The experiments' name of the arm (``ExperimentConfig.env``)."""

    def __init__(self, config: ReachEnvConfig | None = None, reward: str | None = None,
                 render_mode: str | None = None) -> None:
        if config is None:
            config = ReachEnvConfig(experiment=ExperimentConfig(env=self.ARM))
        if reward is not None:
            config = dataclasses.replace(config, reward=reward)
        if config.experiment.env != self.ARM:
            raise ConfigError(f"experiment.env is {config.experiment.env!r}, but "
                              f"{type(self).__name__} is the {self.ARM!r} task")
        if render_mode is not None:
            raise ValueError(f"{type(self).__name__} renders nothing (render_mode "
                             f"{render_mode!r}); plot its info['hand'] instead")
        self.config = config
        self.render_mode = None
        self.task = make_env(config.experiment)
        """The experiments' environment object (PaperArm, Armar3Arm or Arena2D)."""
        self.dims = int(self.task.dims)
        self.action_model = config.experiment.action
        self.reward_model = resolve_reward(config.experiment.reward,
                                           getattr(self.task, "radius", None))
        self.max_step = config.max_step_lengths * self.action_model.step_length
        self.action_scale = 2.0 ** math.ceil(math.log2(self.max_step))
        """Kernel units per action unit (a power of two, so conversions are exact)."""
        self.low = np.asarray(self.task.low, dtype=float)
        self.high = np.asarray(self.task.high, dtype=float)
        self.observation_space = spaces.Box(self.low, self.high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.dims,), dtype=np.float64)
        self._feasible = getattr(self.task, "feasible", None)
        self._limit_punishment = getattr(self.task, "limit_punishment", None)
        start = np.asarray(self.task.start, dtype=float)[None]
        self._start = start
        self._start_hand, self._start_distance, _ = self.task.measure(start,
                                                                     self.task.hand(start))
        self._motor: NormalStreams | None = None
        self._shared_motor = False
        self._state: np.ndarray | None = None
        self._hand = self._start_hand
        self._distance = self._start_distance

    # -- Gymnasium's API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Back to the start posture; ``seed`` reseeds the noise and retries (np_random)."""
        super().reset(seed=seed)
        if not self._shared_motor and (seed is not None or self._motor is None):
            self._motor = NormalStreams([self.np_random], self.dims)
        self._state = self._start.copy()
        self._hand = self._start_hand.copy()
        self._distance = self._start_distance.copy()
        return self._state[0].copy(), self._info(self._distance, np.zeros(1, dtype=bool),
                                                 0.0, np.zeros(self.dims), 0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move by ``action`` × :attr:`action_scale` units with motor noise and the retry."""
        if self._state is None or self._motor is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.dims,) or not np.all(np.isfinite(a)):
            raise ValueError(f"an action is {self.dims} finite numbers, got {action!r}")
        intended = (a * self.action_scale)[None]
        length = math.sqrt(float(intended[0] @ intended[0]))
        if length > self.max_step:
            intended = intended * (self.max_step / length)
        state, act = self._state, self.action_model
        proposal = state + intended + motor_noise(intended, self._motor.draw(ENV_ROW), act)
        new, tries = retry_inside(state, proposal, self.low, self.high, ENV_ROW, self._motor,
                                  act.step_length, act.max_retries, self._feasible)
        hand, distance, touched = self.task.measure(new, self._hand)
        r, units = self._rewards(new, distance, touched)
        self._state, self._hand, self._distance = new, hand, distance
        info = self._info(distance, touched, float(r[0]), units[0], int(tries[0]))
        return new[0].copy(), float(units[0].min()), bool(touched[0]), False, info

    def set_target(self, target: np.ndarray) -> None:
        """Aim the task at ``target`` (metres, 3): the goal-conditioned env's per-episode
        target. The start's distance (reward D's reference) and the current distance follow;
        the arm's posture caches stay valid, which a new task object would lose."""
        if not hasattr(self.task, "radius"):
            raise ValueError(f"{type(self).__name__}'s target is not a sphere: it stays fixed")
        self.task.target = np.asarray(target, dtype=float).reshape(3).copy()
        _, self._start_distance, _ = self.task.measure(self._start, self._start_hand)
        _, self._distance, _ = self.task.measure(
            self._start if self._state is None else self._state, self._hand)

    # -- the one coupling, for the paper's learner -----------------------------------------
    def share_motor_stream(self, streams: NormalStreams | None) -> None:
        """Draw the motor noise and the retries from ``streams`` (a stream of one row) from
        now on, and keep it across ``reset(seed=...)``; None returns to ``np_random``.

        The paper's learner draws its exploration direction and the arm's noise from one
        stream, in that order, each step; sharing it makes a Gymnasium run of the kernel
        learner the very run of ``reach-rl experiment`` for the same seed.
        """
        self._shared_motor = streams is not None
        self._motor = streams

    # -- helpers ---------------------------------------------------------------------------
    def _rewards(self, new: np.ndarray, distance: np.ndarray, touched: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The step reward (1,) and the reward of each angle's units (1, dims)."""
        cfg = self.reward_model
        if self.config.reward == "dense":
            r = np.where(touched, cfg.touch_reward, -distance)
            return r, np.repeat(r[:, None], self.dims, axis=1)
        r = step_reward(self._distance, distance, touched, self._start_distance, cfg)
        extra = None if self._limit_punishment is None else self._limit_punishment(new)
        return r, punished_rewards(r, new, self.low, self.high, cfg, extra)

    def _info(self, distance: np.ndarray, touched: np.ndarray, step_reward_value: float,
              units: np.ndarray, retries: int) -> dict[str, Any]:
        return {"distance": float(distance[0]), "touched": bool(touched[0]),
                "is_success": bool(touched[0]), "hand": self._hand[0].copy(),
                "step_reward": step_reward_value, "unit_rewards": np.asarray(units).copy(),
                "retries": retries}


class PaperArmEnv(ReachEnv):
    """``reach_rl_ros/PaperArm-v0``: the paper's two-segment, four-angle arm."""

    ARM = "paper-arm"


class Armar3ReachEnv(ReachEnv):
    """``reach_rl_ros/Armar3Reach-v0``: the ARMAR-III right arm in Soechting–Flanders space
    (Pinocchio IK); postures beyond the joint limits are retried like the borders."""

    ARM = "armar3"


class Arena2DEnv(ReachEnv):
    """``reach_rl_ros/Arena2D-v0``: the coaching report's 2-D arena with a square goal."""

    ARM = "arena2d"

"""Goal-conditioned reaching (Gymnasium's ``GoalEnv`` layout): a new target every episode,
for learners that take the goal as an input, such as SAC with hindsight experience replay.

The arm, its motor noise, the retry at the borders and the touch that ends an episode are
:class:`~reach_rl_ros.gym.envs.ReachEnv`'s; what changes is the target and the reward.

* **targets**: each ``reset`` draws one from the reachable workspace as ``reach-rl
  generalize`` draws its targets (:func:`~reach_rl_ros.experiments.generalize.reachable_hands`:
  the hand of a posture drawn uniformly from the kernel box that the arm realises, at least
  ``min_start_distance`` from the hand at the start and not touched there), from the env's
  ``np_random``; ``reset(options={"target": xyz})`` fixes it instead (evaluation on given
  targets).
* **observation**: a Dict of ``observation`` (the posture in kernel units, as ReachEnv's),
  ``achieved_goal`` (the hand, metres) and ``desired_goal`` (the target, metres).
* **reward** (``reward=``), a function of the two goals alone, so that a replay buffer can
  pay a transition for another goal (:meth:`GoalReachEnv.compute_reward`, vectorised):
  ``sparse`` (default), 0 at the touch and −1 every other step, the usual reward for
  hindsight replay; ``dense``, ReachEnv's dense reward (minus the distance, the touch reward
  at the touch). The paper's reward D is not offered: it depends on the previous step's
  distance and the start's, which the goals do not carry.

The touch is the hand's end point inside the target sphere (``touch_detection`` endpoint);
the swept touch depends on the previous hand and is refused for the same reason as reward D.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from reach_rl_ros.config import ConfigError, GeneralizeConfig
from reach_rl_ros.config.gym_env import ReachEnvConfig
from reach_rl_ros.experiments.generalize import reachable_hands
from reach_rl_ros.gym.envs import ReachEnv

GOAL_REWARDS = ("sparse", "dense")
SPARSE_MISS, SPARSE_TOUCH = -1.0, 0.0
"""The sparse reward of a step that misses the target, and of the touch."""
GOAL_BOUND = 4.0
"""The goal spaces' half-width (metres): beyond every hand of the project's arms (the paper
arm's reaches 2 m from its origin; ARMAR-III's, in its base frame, under 2 m as sampled)."""
MIN_START_DISTANCE = GeneralizeConfig().min_start_distance
"""Targets nearer the start's hand are not drawn (metres): ``reach-rl generalize``'s rule."""


class GoalReachEnv(ReachEnv):
    """A reaching task with a target drawn per episode (see the module docstring)."""

    ARM: ClassVar[str] = "paper-arm"

    def __init__(self, config: ReachEnvConfig | None = None, reward: str = "sparse",
                 min_start_distance: float = MIN_START_DISTANCE,
                 render_mode: str | None = None) -> None:
        if reward not in GOAL_REWARDS:
            raise ConfigError(f"reward must be one of {', '.join(GOAL_REWARDS)}, got {reward!r}")
        super().__init__(config, render_mode=render_mode)
        arm = getattr(self.config.experiment, self.ARM.replace("-", "_"))
        if arm.touch_detection != "endpoint":
            raise ConfigError("the goal env needs touch_detection 'endpoint': a swept touch "
                              "is not a function of the two goals")
        self.goal_reward = reward
        self.min_start_distance = float(min_start_distance)
        self.radius = float(self.task.radius)  # type: ignore[attr-defined]
        self.touch_reward = float(self.reward_model.touch_reward)
        goal = spaces.Box(-GOAL_BOUND, GOAL_BOUND, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Dict({  # type: ignore[assignment]
            "observation": spaces.Box(self.low, self.high, dtype=np.float64),
            "achieved_goal": goal, "desired_goal": goal})

    @property
    def target(self) -> np.ndarray:
        """This episode's target (metres)."""
        return np.asarray(self.task.target, dtype=float).copy()  # type: ignore[attr-defined]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:  # type: ignore[override]
        """Back to the start posture with a new target (drawn, or ``options["target"]``)."""
        posture, info = super().reset(seed=seed)
        target = None if options is None else options.get("target")
        if target is None:
            target = reachable_hands(self.task, 1, self.np_random, self.min_start_distance)[0]
        target = np.asarray(target, dtype=float)
        if target.shape != (3,) or not np.all(np.abs(target) <= GOAL_BOUND):
            raise ValueError(f"a target is 3 coordinates within ±{GOAL_BOUND} m, got "
                             f"{target!r}")
        self.set_target(target)
        hand = info["hand"]
        info["distance"] = float(np.linalg.norm(hand - target))
        return self._goal_observation(posture, hand), self._goal_info(info)

    def step(self, action: np.ndarray
             ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:  # type: ignore[override]
        """ReachEnv's step; the reward is :meth:`compute_reward` of the hand and the target."""
        posture, _, terminated, truncated, info = super().step(action)
        reward = float(self.compute_reward(info["hand"], self.target, info))
        return (self._goal_observation(posture, info["hand"]), reward, terminated, truncated,
                self._goal_info(info))

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray,
                       info: Any) -> np.ndarray:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was the target, over
        any leading batch shape (HER relabels a batch of stored transitions at once). The
        touch test is the task's own (squared distance within the radius squared)."""
        diff = np.asarray(achieved_goal, dtype=float) - np.asarray(desired_goal, dtype=float)
        d2 = np.einsum("...d,...d->...", diff, diff)
        touched = d2 <= self.radius**2
        if self.goal_reward == "sparse":
            return np.where(touched, SPARSE_TOUCH, SPARSE_MISS)
        return np.where(touched, self.touch_reward, -np.sqrt(d2))

    def _goal_observation(self, posture: np.ndarray, hand: np.ndarray) -> dict[str, np.ndarray]:
        return {"observation": np.asarray(posture, dtype=np.float64).copy(),
                "achieved_goal": np.asarray(hand, dtype=np.float64).copy(),
                "desired_goal": self.target}

    @staticmethod
    def _goal_info(info: dict[str, Any]) -> dict[str, Any]:
        """ReachEnv's info without the paper reward's terms (not this env's reward)."""
        return {k: v for k, v in info.items() if k not in ("step_reward", "unit_rewards")}


class PaperArmReachGoalEnv(GoalReachEnv):
    """``reach_rl_ros/PaperArmReachGoal-v0``: the paper's arm, a target per episode."""

    ARM = "paper-arm"


class Armar3ReachGoalEnv(GoalReachEnv):
    """``reach_rl_ros/Armar3ReachGoal-v0``: the ARMAR-III right arm, a target per episode."""

    ARM = "armar3"

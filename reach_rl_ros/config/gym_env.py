"""The Gymnasium environments' configuration: which task, which reward, how long a step may be.

The task itself (start, target, success sphere or square, step length, motor noise, retries
and the paper's reward structures) is an :class:`~reach_rl_ros.config.ExperimentConfig`, so
a Gymnasium env and ``reach-rl experiment`` are configured by the same fields.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from reach_rl_ros.config.components import ExperimentConfig
from reach_rl_ros.config.validation import ConfigError, choice, in_range

GYM_REWARDS = ("paper", "dense")
"""paper: the configured reward structure (A–E) with its constraint punishment; dense: minus
the hand's distance to the target each step, the touch reward at the touch."""


@dataclass(frozen=True)
class ReachEnvConfig:
    """A Gymnasium reaching env: the task of ``experiment`` and the reward the agent sees."""

    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    """The task (``env`` names the arm; the env class sets it), its action model and rewards;
    the kernel, learning and protocol sections are the kernel agent's, not the env's."""
    reward: str = "paper"
    """paper or dense (:data:`GYM_REWARDS`)."""
    max_step_lengths: float = 1.25
    """A step (action) is at most this many step lengths long; a longer one is shortened.
    Deep learners then move as fast as the paper's learner, whose smoothed steps measured at
    most 1.04 (paper arm) and 1.10 (arena) step lengths over 5 × 120 default trials."""

    def __post_init__(self) -> None:
        if not isinstance(self.experiment, ExperimentConfig):
            raise ConfigError(f"experiment must be an ExperimentConfig, got "
                              f"{type(self.experiment).__name__}")
        choice("reward", self.reward, GYM_REWARDS)
        in_range("max_step_lengths", self.max_step_lengths, 1.0, 10.0)

    def with_overrides(self, overrides: dict[str, Any]) -> ReachEnvConfig:
        """A copy with ``reward``/``max_step_lengths`` and ``section.field`` task settings."""
        own = {k: v for k, v in overrides.items() if k in ("reward", "max_step_lengths")}
        task = {k: v for k, v in overrides.items() if k not in own}
        return dataclasses.replace(self, experiment=self.experiment.with_overrides(task), **own)

"""Named learners that differ from the experiment defaults (:class:`ExperimentConfig`).

The experiment defaults are step 400 units and μ 1 (docs/DECISIONS.md, point 1). The ROS 2
nodes, the demo and the coaching experiments keep the learner their tests and results were
measured with, :data:`MEASURED_LEARNER`; moving them to the defaults' learner is a separate
decision (it needs a harder task for the coaching results).
"""

from __future__ import annotations

from dataclasses import dataclass

from reach_rl_ros.config.components import ActionConfig, LearningConfig


@dataclass(frozen=True)
class LearnerPreset:
    """A learner given by its step length (kernel units) and learning rate μ."""

    step_length: float
    """``action.step_length``."""
    learning_rate: float
    """``learning.learning_rate`` (μ)."""

    def __post_init__(self) -> None:  # the sections' own rules
        ActionConfig(step_length=self.step_length)
        LearningConfig(learning_rate=self.learning_rate)

    @property
    def overrides(self) -> dict[str, float]:
        """The preset as ``ExperimentConfig.with_overrides`` (and ``--set``) keys."""
        return {"action.step_length": self.step_length,
                "learning.learning_rate": self.learning_rate}


MEASURED_LEARNER = LearnerPreset(step_length=250.0, learning_rate=0.9)
"""The learner the nodes' integration tests, the demo and the coaching results (over topics
and in ``reach-rl coach-experiment``) were measured with: step 250 units, μ 0.9, the experiment
defaults until 2026-12-13. With the current defaults (step 400, μ 1) the ARMAR-III learner
alone reaches the target from its first trial, which leaves coaching little to show."""

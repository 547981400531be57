"""Named learners: the paper-faithful default and the two others the results were measured with.

The experiment defaults (:class:`ActionConfig`, :class:`LearningConfig`) are
:data:`FAITHFUL_LEARNER`: step 400 units, μ 0.97 and γ 0.4, inside eq. 5's μ < 1 and γ < 1
(docs/DECISIONS.md, point 2). It is the one learner of the experiments, the ROS 2 nodes, the
demo and the coaching experiments (point 1). :data:`BEYOND_PAPER_LEARNER` (μ = 1, γ = 0) was
the default until 2026-12-15 and most tables in docs/RESULTS.md were measured with it;
:data:`MEASURED_LEARNER` was the nodes' and coaching's learner until 2026-12-18.
"""

from __future__ import annotations

from dataclasses import dataclass

from reach_rl_ros.config.components import ActionConfig, LearningConfig


@dataclass(frozen=True)
class LearnerPreset:
    """A learner given by its step length (kernel units), learning rate μ and discount γ."""

    step_length: float
    """``action.step_length``."""
    learning_rate: float
    """``learning.learning_rate`` (μ)."""
    discount: float
    """``learning.discount`` (γ)."""

    def __post_init__(self) -> None:  # the sections' own rules
        ActionConfig(step_length=self.step_length)
        LearningConfig(learning_rate=self.learning_rate, discount=self.discount)

    @property
    def within_the_paper(self) -> bool:
        """Whether eq. 5's constraints hold: μ < 1 and γ < 1."""
        return self.learning_rate < 1.0 and self.discount < 1.0

    @property
    def overrides(self) -> dict[str, float]:
        """The preset as ``ExperimentConfig.with_overrides`` (and ``--set``) keys."""
        return {"action.step_length": self.step_length,
                "learning.learning_rate": self.learning_rate,
                "learning.discount": self.discount}


FAITHFUL_LEARNER = LearnerPreset(step_length=ActionConfig().step_length,
                                 learning_rate=LearningConfig().learning_rate,
                                 discount=LearningConfig().discount)
"""The experiment defaults: step 400, μ 0.97, γ 0.4. Chosen by measurement among μ 0.3-0.999
and γ 0-0.9 as the one that meets the paper's bar (D + 35, 20 training trials, 50 repeats:
≤ 14 mean test steps, ≥ 90 % success) on seeds 0-3 (docs/RESULTS.md, "The paper-faithful
learner")."""

BEYOND_PAPER_LEARNER = LearnerPreset(step_length=400.0, learning_rate=1.0, discount=0.0)
"""Beyond the paper: μ = 1 breaks eq. 5's μ < 1 (each taken unit becomes its latest target, so
an exact zero there makes the step fall back to a random direction), and γ = 0 drops the
recurrence. It was the default until 2026-12-15. It meets the bar with more margin than any
faithful learner measured: 10.5-11.5 steps and 97.1-98.6 % on seeds 0-3 (docs/DECISIONS.md,
point 2)."""

MEASURED_LEARNER = LearnerPreset(step_length=250.0, learning_rate=0.9, discount=0.0)
"""The learner of the nodes, the demo and the coaching experiments until 2026-12-18, and of the
experiments until 2026-12-13: step 250 units, μ 0.9, γ 0 (``scripts/coached_mode_stats.py
--learner measured``)."""

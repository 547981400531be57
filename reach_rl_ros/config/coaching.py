"""The coaching configs (the report's eqs. 8 and 9 and its protocol).

:class:`CoachRule` is the rule a coached learner learns by; the coaching experiment
(:class:`CoachingConfig`), the learner node's coached mode
(:class:`~reach_rl_ros.config.nodes.LearnerCoachingConfig`) and the event-stepped agent all
hold one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from reach_rl_ros.config.components import REWARD_STRUCTURES, RewardConfig
from reach_rl_ros.config.validation import ConfigError, choice, in_range, positive_int

COACH_VARIANTS = ("euclidean", "directional", "no_recurrence")
"""The report's three coaching rules."""


@dataclass(frozen=True)
class CoachRule:
    """How a coached learner learns from the difference of its virtual step and the teacher's.

    ``euclidean``: eq. 8 with p = ‖Δᵗ − Δˡ‖ for every direction; ``directional``: eq. 8 with
    each direction's own |Δᵗ_j − Δˡ_j|; ``no_recurrence``: eq. 9 (target −p, no γ·Q(s′)) with
    the p named by ``no_recurrence_p``. Steps are measured in step lengths.
    """

    variant: str = "directional"
    discount: float = 0.5
    """γ of eq. 8 (the recurrence) while coached."""
    no_recurrence_p: str = "euclidean"
    """Which punishment eq. 9 uses: euclidean or directional (the report does not say)."""
    punish_units: str = "virtual"
    """virtual: the units along the learner's own virtual step learn; teacher: those along the
    teacher's step."""

    def __post_init__(self) -> None:
        choice("coaching.variant", self.variant, COACH_VARIANTS)
        in_range("coaching.discount", self.discount, 0.0, 1.0, high_open=True)
        choice("coaching.no_recurrence_p", self.no_recurrence_p, ("euclidean", "directional"))
        choice("coaching.punish_units", self.punish_units, ("virtual", "teacher"))

    @property
    def punishment_kind(self) -> str:
        return self.no_recurrence_p if self.variant == "no_recurrence" else self.variant


COACH_RULE_SETTINGS = {"coached_discount": "discount", "no_recurrence_p": "no_recurrence_p",
                       "punish_units": "punish_units"}
"""The :class:`CoachingConfig` settings (``reach-rl coach-experiment --set coaching.<name>``,
and the keys of :meth:`CoachingConfig.to_dict`) that are fields of its rule: setting → field."""


@dataclass(frozen=True)
class CoachingConfig:
    """The report's coaching protocol (``reach-rl coach-experiment``): a teacher learns, each
    variant's learner is coached by it, released and then learns alone.

    Its settings, as the command line and the result files name them, are flat
    (:meth:`to_dict`, :meth:`from_dict`): the rule's ``discount`` is ``coached_discount`` there.
    """

    teacher_trials: int = 40
    """Ordinary learning trials that make the teacher (then frozen)."""
    coached_trials: int = 20
    free_trials: int = 20
    coach_rule: CoachRule = field(default_factory=CoachRule)
    """The rule while coached: its discount is γ of eq. 8 (the coach-free phase uses
    learning.discount), with its no_recurrence_p and punish_units. The experiment runs several
    variants, each with this rule's settings (:meth:`rule`): the rule's own variant is unused."""
    flip_at_release: bool = True
    release_reward: str | None = None
    """The reward structure the learner learns by (``reward.structure`` for it alone), the
    task it is coached for and then learns alone; None: the experiment's. The teacher always
    learns with the experiment's reward, so a sparse release reward (A, touch only) measures
    coaching where learning alone is hard. The rest of the reward config (touch reward,
    constraint punishment) is the experiment's for both. While coached the learner learns
    only from the coach's punishment, so this reward acts in the coach-free phase."""

    def __post_init__(self) -> None:
        positive_int("coaching.teacher_trials", self.teacher_trials)
        if self.release_reward is not None:
            choice("coaching.release_reward", self.release_reward, REWARD_STRUCTURES)
        positive_int("coaching.coached_trials", self.coached_trials, minimum=0)
        positive_int("coaching.free_trials", self.free_trials)
        if not isinstance(self.coach_rule, CoachRule):
            raise ConfigError(f"coaching.coach_rule must be a CoachRule, got {self.coach_rule!r}")
        if not isinstance(self.flip_at_release, bool):
            raise ConfigError("coaching.flip_at_release must be true or false")

    def rule(self, variant: str) -> CoachRule:
        """The learning rule of ``variant`` with this protocol's settings."""
        return dataclasses.replace(self.coach_rule, variant=variant)

    def learner_reward(self, reward: RewardConfig) -> RewardConfig:
        """The reward config the learner learns by: the experiment's ``reward`` (the
        teacher's) with :attr:`release_reward` as its structure, if set."""
        if self.release_reward is None:
            return reward
        return dataclasses.replace(reward, structure=self.release_reward)

    def to_dict(self) -> dict[str, Any]:
        """The flat settings (the ``coaching`` section of a coach-experiment result file)."""
        out: dict[str, Any] = {"teacher_trials": self.teacher_trials,
                               "coached_trials": self.coached_trials,
                               "free_trials": self.free_trials}
        for setting, name in COACH_RULE_SETTINGS.items():
            out[setting] = getattr(self.coach_rule, name)
        out["flip_at_release"] = self.flip_at_release
        out["release_reward"] = self.release_reward
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> CoachingConfig:
        """The config with the flat settings ``values`` (any of :meth:`to_dict`'s keys; the
        others keep their defaults). Unknown or bad settings raise a ConfigError naming them
        as ``coaching.<setting>``."""
        own = [f.name for f in dataclasses.fields(cls) if f.name != "coach_rule"]
        for key in values:
            if key not in own and key not in COACH_RULE_SETTINGS:
                raise ConfigError(f"unknown setting {'coaching.' + str(key)!r}")
        if "coached_discount" in values:  # named as the setting, not as the rule's field
            in_range("coaching.coached_discount", values["coached_discount"], 0.0, 1.0,
                     high_open=True)
        rule = CoachRule(**{name: values[setting] for setting, name in COACH_RULE_SETTINGS.items()
                            if setting in values})
        return cls(coach_rule=rule, **{key: values[key] for key in own if key in values})

"""The coaching rule's configuration (the report's eqs. 8 and 9): one dataclass that the
coaching experiment, the learner node's coached mode and the event-stepped agent all hold."""

from __future__ import annotations

from dataclasses import dataclass

from reach_rl_ros.config.validation import choice, in_range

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

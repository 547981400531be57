"""Environments the learner can act in, all behind the small :class:`Environment` interface."""

from .base import Environment
from .paper_arm import PaperArm

__all__ = ["Environment", "PaperArm"]

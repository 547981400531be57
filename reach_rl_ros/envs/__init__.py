"""Environments the learner can act in, all behind the small :class:`Environment` interface."""

from .armar3 import Armar3Arm
from .base import ConstrainedEnvironment, Environment
from .paper_arm import PaperArm

__all__ = ["Armar3Arm", "ConstrainedEnvironment", "Environment", "PaperArm"]

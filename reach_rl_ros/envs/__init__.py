"""Environments the learner can act in, all behind the small :class:`Environment` interface."""

from .arena2d import Arena2D
from .armar3 import Armar3Arm
from .base import ConstrainedEnvironment, Environment
from .paper_arm import PaperArm

__all__ = ["Arena2D", "Armar3Arm", "ConstrainedEnvironment", "Environment", "PaperArm"]

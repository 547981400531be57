"""Environments the learner can act in, all behind the small :class:`Environment` interface."""

from reach_rl_ros.envs.arena2d import Arena2D
from reach_rl_ros.envs.armar3 import Armar3Arm
from reach_rl_ros.envs.base import ConstrainedEnvironment, Environment
from reach_rl_ros.envs.paper_arm import PaperArm

__all__ = ["Arena2D", "Armar3Arm", "ConstrainedEnvironment", "Environment", "PaperArm"]

"""Configuration, the package's leaf layer: one validated dataclass per component.

Nothing here imports the rest of the package. :mod:`.components` holds the learning and
environment configs (mirrored by ``config/experiment.yaml``), :mod:`.coaching` the coaching rule
and protocol, :mod:`.presets` named learners (the paper-faithful default, the
beyond-the-paper μ = 1, and the one the nodes and the coaching results use),
:mod:`.nodes` the nodes' configs (mirrored by ``config/<node>.yaml``, written by
:mod:`.params_file`), and :mod:`.ros_parameters` the mapping of config dataclasses onto ROS
parameters; :mod:`.validation` the checks they share.
"""

from reach_rl_ros.config.components import (
    BACKENDS,
    ENGINES,
    ENVIRONMENTS,
    REWARD_STRUCTURES,
    UNITS_PER_TURN,
    ActionConfig,
    ArenaConfig,
    Armar3Config,
    ArmKinematicsConfig,
    BackendConfig,
    ExperimentConfig,
    GeneralizeConfig,
    KernelConfig,
    LearningConfig,
    PaperArmConfig,
    PathLimitConfig,
    ProtocolConfig,
    RewardConfig,
    armar3_joint_names,
    parse_value,
)
from reach_rl_ros.config.validation import (
    ConfigError,
    choice,
    finite,
    in_range,
    positive_int,
    vector,
)

__all__ = [
    "BACKENDS",
    "ENGINES",
    "ENVIRONMENTS",
    "REWARD_STRUCTURES",
    "UNITS_PER_TURN",
    "ActionConfig",
    "ArenaConfig",
    "ArmKinematicsConfig",
    "Armar3Config",
    "BackendConfig",
    "ConfigError",
    "ExperimentConfig",
    "GeneralizeConfig",
    "KernelConfig",
    "LearningConfig",
    "PaperArmConfig",
    "PathLimitConfig",
    "ProtocolConfig",
    "RewardConfig",
    "armar3_joint_names",
    "choice",
    "finite",
    "in_range",
    "parse_value",
    "positive_int",
    "vector",
]

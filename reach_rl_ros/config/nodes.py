"""The ROS nodes' configs: one frozen dataclass per node, mirrored by ``config/<node>.yaml``.

Each is validated on construction (as in :mod:`~reach_rl_ros.config.components`), so a bad
parameter value is refused with a ConfigError naming it, at startup and at run time alike.
Their fields carry the ROS parameter metadata of :mod:`~reach_rl_ros.config.ros_parameters`
(descriptions, ranges, read-only); :mod:`~reach_rl_ros.config.params_file` writes the params
files from them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from reach_rl_ros.config.coaching import COACH_VARIANTS, CoachRule
from reach_rl_ros.config.components import (
    AMPLITUDE_MAX,
    ANGLE_DEG_MAX,
    COUNT_MAX,
    DISTANCE_MAX,
    IK_MAX_ITERATIONS,
    KERNEL_UNITS_MAX,
    REP103_FORWARD,
    REP103_OUTWARD,
    REP103_UP,
    REWARD_MAX,
    SUCCESS_FACTOR_MAX,
    UNITS_PER_TURN,
    ActionConfig,
    Armar3Config,
    ArmKinematicsConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
    armar3_joint_names,
    target_field_kernels,
)
from reach_rl_ros.config.ros_parameters import (
    DESCRIPTIONS,
    FIELD_CONSTRAINTS,
    ORDER,
    PREFIX,
    RANGES,
    READ_ONLY,
    param,
)
from reach_rl_ros.config.validation import (
    ConfigError,
    choice,
    each_in_range,
    file_name,
    in_range,
    positive_int,
    vector,
)

RATE_RANGE = (1.0, 1000.0)
CLOCK_RATE_RANGE = (1.0, 10000.0)
REAL_TIME_FACTOR_RANGE = (0.01, 1000.0)
VELOCITY_SCALE_RANGE = (0.001, 1.0)
"""velocity_scale: a fraction of the URDF velocity limits, in (0, 1] (0.1 % at least)."""
COMMAND_INTERFACES = ("forward_position", "joint_trajectory")
SPEED_RANGE = (0.0, 100.0)
ANGLE_DEG_RANGE = (-ANGLE_DEG_MAX, ANGLE_DEG_MAX)
"""Each value of a configured posture or parameter bound (degrees): one turn either way."""
YAW_REFERENCE_RANGE = (-2 * ANGLE_DEG_MAX, 2 * ANGLE_DEG_MAX)
"""Each yaw reference (degrees): two turns, so a reference may sit a turn off the bounds."""
UNIT_RANGE = (-1.0, 1.0)
"""Each component of a unit vector."""
SEED_RANGE = (0, 2**31 - 1)
COUNT_RANGE = (0, COUNT_MAX)
POSITION_RANGE_M = (-10.0, 10.0)
"""Each coordinate of a point in base_frame (m): a robot's reach is a few metres."""


def _text(name: str, value: Any) -> None:
    if not isinstance(value, str):
        raise ConfigError(f"{name} must be a string, got {value!r}")


def _names(name: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, str) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{name} must be a list of non-empty names, got {value!r}")
    items = tuple(value)
    if not items:
        raise ConfigError(f"{name} must name at least one joint")
    if len(set(items)) != len(items):
        raise ConfigError(f"{name} must not repeat a name, got {items!r}")
    return items


@dataclass(frozen=True)
class ArmSimConfig:
    """The arm simulator: ros2_control's forward_command_controller + joint_state_broadcaster."""

    urdf_path: str = param("", "URDF file of the robot; empty: the packaged ARMAR-III model",
                           read_only=True)
    robot_description: str = param(
        "", "URDF XML of the robot; wins over urdf_path when set", read_only=True)
    joints: tuple[str, ...] = param(
        armar3_joint_names("right"),
        "Joints commanded by forward_position_controller/commands, in the order of its values "
        "(like forward_position_controller's joints parameter)", read_only=True)
    rate_hz: float = param(100.0, "joint_states publishing rate (Hz)", range=RATE_RANGE)
    max_joint_speed: float = param(
        0.0, "Top joint speed (rad/s) on the way to a command, below the URDF velocity "
        "limits; 0: the URDF velocity limits alone", range=SPEED_RANGE)
    instant_motion_simulation_only: bool = param(
        False, "Simulation only, never for a real arm: commands are reached at once, ignoring "
        "the URDF velocity limits and max_joint_speed")
    publish_clock: bool = param(
        False, "Publish /clock (rosgraph_msgs/Clock; sim time starting at the wall time of "
        "start) and run the motion in it; give every node use_sim_time:=true", read_only=True)
    real_time_factor: float = param(
        1.0, "With publish_clock: sim seconds per wall second (e.g. 10: ten times faster)",
        range=REAL_TIME_FACTOR_RANGE)
    clock_rate_hz: float = param(
        1000.0, "With publish_clock: /clock messages per wall second (each advances sim time "
        "by real_time_factor / clock_rate_hz)", range=CLOCK_RATE_RANGE)
    publish_on_command: bool = param(
        True, "Publish joint_states right after a command, so a listener need not wait for the "
        "timer")
    initial_positions_deg: tuple[float, ...] = param(
        (), "Start posture (degrees), one value per movable URDF joint in URDF order; "
        "empty: all zero (clamped to the limits)", read_only=True, range=ANGLE_DEG_RANGE)

    def __post_init__(self) -> None:
        _text("arm_sim.urdf_path", self.urdf_path)
        _text("arm_sim.robot_description", self.robot_description)
        object.__setattr__(self, "joints", _names("arm_sim.joints", self.joints))
        in_range("arm_sim.rate_hz", self.rate_hz, *RATE_RANGE)
        in_range("arm_sim.max_joint_speed", self.max_joint_speed, *SPEED_RANGE)
        for name in ("instant_motion_simulation_only", "publish_clock"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"arm_sim.{name} must be true or false, got "
                                  f"{getattr(self, name)!r}")
        in_range("arm_sim.real_time_factor", self.real_time_factor, *REAL_TIME_FACTOR_RANGE)
        in_range("arm_sim.clock_rate_hz", self.clock_rate_hz, *CLOCK_RATE_RANGE)
        if not isinstance(self.publish_on_command, bool):
            raise ConfigError(f"arm_sim.publish_on_command must be true or false, got "
                              f"{self.publish_on_command!r}")
        initial = self.initial_positions_deg
        if isinstance(initial, str) or not isinstance(initial, Sequence):
            raise ConfigError(f"arm_sim.initial_positions_deg must be a list of numbers, got "
                              f"{initial!r}")
        initial = vector("arm_sim.initial_positions_deg", initial, len(initial))
        each_in_range("arm_sim.initial_positions_deg", initial, *ANGLE_DEG_RANGE)
        object.__setattr__(self, "initial_positions_deg", initial)


KINEMATICS_DESCRIPTIONS = {
    "joints": "The arm's 7 joints (3 shoulder, 2 elbow, 2 wrist); also the order of "
              "forward_position_controller/commands",
    "base_frame": "Frame of hand_pose and of the axes below",
    "shoulder_frame": "Shoulder centre (origin of the arm parameters)",
    "elbow_frame": "Elbow centre",
    "wrist_frame": "Wrist centre",
    "tcp_frame": "Tool centre point: the hand of hand_pose",
    "lateral_axis": "Shoulder frame x (outward) as a unit vector in base_frame",
    "forward_axis": "Shoulder frame y (forward) as a unit vector in base_frame",
    "up_axis": "Shoulder frame z (up) as a unit vector in base_frame",
    "held_joints_deg": "Forearm roll and the two wrist joints (degrees), held during IK",
    "ik_max_iterations": "Iteration budget of the IK from the warm-start seed",
}
KINEMATICS_RANGES = {  # never stricter than ArmKinematicsConfig (it has the last word)
    "lateral_axis": UNIT_RANGE,
    "forward_axis": UNIT_RANGE,
    "up_axis": UNIT_RANGE,
    "held_joints_deg": ANGLE_DEG_RANGE,
    "ik_tolerance_m": (0.0, 1.0),
    "reach_tolerance_m": (0.0, 1.0),
    "ik_max_iterations": (1, IK_MAX_ITERATIONS),
    "ik_damping": (0.0, 1.0),
}
KINEMATICS_READ_ONLY = ("joints",)
"""The joint order is the command topic's layout, shared with the arm: fixed at startup."""


@dataclass(frozen=True)
class KinematicsNodeConfig:
    """The kinematics node: joints ↔ arm parameters and the hand pose, for one URDF arm.

    ``arm`` is an :class:`ArmKinematicsConfig` whose fields are parameters of the same names
    (``joints``, ``base_frame``, ...; no prefix).
    """

    urdf_path: str = param("", "URDF file of the robot; empty: the packaged ARMAR-III model",
                           read_only=True)
    robot_description: str = param(
        "", "URDF XML of the robot; wins over urdf_path when set", read_only=True)
    publish_robot_description: bool = param(
        True, "Publish the URDF the node runs with on robot_description (transient local, as "
        "robot_state_publisher does; false where robot_state_publisher runs)", read_only=True)
    yaw_reference_deg: tuple[float, float, float, float] = param(
        (60.0, 75.0, 90.0, 30.0),
        "Yaws on arm_parameter_states are unwrapped to within 180° of this posture's yaws "
        "(degrees; the centres of the learner's default bounds; elevations are unused)",
        constraints="4 values", range=YAW_REFERENCE_RANGE)
    velocity_scale: float = param(
        1.0, "Commands move no joint faster than its URDF velocity limit times this",
        range=VELOCITY_SCALE_RANGE)
    command_rate_hz: float = param(
        100.0, "forward_position: commands per second on the way to an IK result (node "
        "clock: sim time under use_sim_time)", range=RATE_RANGE)
    command_interface: str = param(
        "forward_position", "forward_position: a stream of position steps on "
        "forward_position_controller/commands; joint_trajectory: one trajectory_msgs/"
        "JointTrajectory per IK result on joint_trajectory_controller/joint_trajectory "
        "(time_from_start from the same limits)",
        constraints="one of " + ", ".join(COMMAND_INTERFACES))
    arrival_tolerance_deg: float = param(
        0.01, "The arm has arrived at a command's goal when, the whole stream sent, every "
        "joint is at it, or within this of it (degrees) for 3 joint states in a row; then the "
        "command is echoed on arm_parameter_command_reached", range=(1e-6, 10.0))
    arm: ArmKinematicsConfig = field(
        default_factory=ArmKinematicsConfig,
        metadata={PREFIX: "", DESCRIPTIONS: KINEMATICS_DESCRIPTIONS, RANGES: KINEMATICS_RANGES,
                  READ_ONLY: KINEMATICS_READ_ONLY})

    def __post_init__(self) -> None:
        _text("kinematics.urdf_path", self.urdf_path)
        _text("kinematics.robot_description", self.robot_description)
        if not isinstance(self.publish_robot_description, bool):
            raise ConfigError("kinematics.publish_robot_description must be true or false, got "
                              f"{self.publish_robot_description!r}")
        in_range("kinematics.velocity_scale", self.velocity_scale, *VELOCITY_SCALE_RANGE)
        in_range("kinematics.command_rate_hz", self.command_rate_hz, *RATE_RANGE)
        choice("kinematics.command_interface", self.command_interface, COMMAND_INTERFACES)
        in_range("kinematics.arrival_tolerance_deg", self.arrival_tolerance_deg, 1e-6, 10.0)
        ref = vector("kinematics.yaw_reference_deg", self.yaw_reference_deg, 4)
        each_in_range("kinematics.yaw_reference_deg", ref, *YAW_REFERENCE_RANGE)
        object.__setattr__(self, "yaw_reference_deg", ref)
        if not isinstance(self.arm, ArmKinematicsConfig):
            raise ConfigError(f"kinematics.arm must be an ArmKinematicsConfig, got {self.arm!r}")


LEARNER_MODES = ("learn", "exploit", "idle", "coached")
TARGET_MODES = ("per_target", "field")
"""per_target: the paper's learner, its own weights for each target (from zero for a new one);
field: one field over (posture, target) for every target, so what was learned for some
carries to a target never seen (learners.target_field; docs/RESULTS.md)."""
"""learn: trials that learn; exploit: trials with the learned policy, no learning (noise
stays); idle: no trials (a running one is abandoned and undone); coached: trials that execute
the coach's steps and learn from the difference to the learner's own (then learn)."""
_ARMAR = Armar3Config()


WORKSPACE_RADIUS_M = 3.0
"""Default bound on positions taken from messages (m from the base origin): the packaged
ARMAR-III hand stays within 2 m of base_link."""
WORKSPACE_RANGE = (0.01, 1000.0)
SHOULDER_POSITION = (0.123, -0.232, 1.375)
"""The packaged ARMAR-III right shoulder centre in base_link (m; REP 103: 0.123 m forward,
0.232 m to the right)."""
UPPER_ARM_M, FOREARM_M = 0.3106, 0.3701
ARM_REACH_M = round(UPPER_ARM_M + FOREARM_M, 4)
"""Its longest shoulder-to-hand distance (m): the largest over the learner's parameter box."""

_UNITS = (0.0, KERNEL_UNITS_MAX)
SECTION_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    # Never narrower than what the config accepts: the config has the last word, with its own
    # message (e.g. for open bounds such as a step length of exactly 0). Every bound is finite
    # and the config refuses what lies beyond it (test/test_parameter_ranges.py).
    "kernels": {"count": (1, COUNT_MAX), "diameter_min": _UNITS, "diameter_max": _UNITS,
                "space_size": _UNITS, "cell_size": _UNITS, "sigma": _UNITS,
                "amplitude": (0.0, AMPLITUDE_MAX)},
    "action": {"step_length": (0.0, UNITS_PER_TURN), "smoothing": (0.0, 1.0),
               "noise_fraction": (0.0, 1.0), "max_retries": (1, COUNT_MAX)},
    "learning": {"learning_rate": (0.0, 1.0), "discount": (0.0, 1.0)},
    "reward": {"slope": (0.0, REWARD_MAX), "distance_offset": (0.0, DISTANCE_MAX),
               "touch_reward": (0.0, REWARD_MAX), "constant_reward": (0.0, REWARD_MAX),
               "away_threshold": (0.0, DISTANCE_MAX), "differential_gain": (0.0, REWARD_MAX),
               "punishment_max": (0.0, REWARD_MAX), "punishment_zone": (0.0, 0.5)},
    "path_limit": {"initial": (1, COUNT_MAX), "success_factor": (1.0, SUCCESS_FACTOR_MAX),
                   "failure_increment": COUNT_RANGE},
}


def _section(name: str, read_only: tuple[str, ...] = ()) -> dict[str, Any]:
    return {READ_ONLY: read_only, RANGES: SECTION_RANGES[name]}


COACH_RULE_DESCRIPTIONS = {
    "variant": "euclidean | directional | no_recurrence: the report's coaching rules (eq. 8 "
               "with one p for all directions, eq. 8 per direction, eq. 9 without recurrence)",
    "discount": "γ of eq. 8 while coached",
    "no_recurrence_p": "Punishment eq. 9 uses: euclidean | directional",
    "punish_units": "Units that learn: virtual (along the learner's own step) | teacher (along "
                    "the coach's)",
}


@dataclass(frozen=True)
class LearnerCoachingConfig:
    """The learner's ``coached`` mode: the report's coaching over the coach_command topic.

    While coached, each step executes the coach's step (smoothed, with motor noise) and the
    learner learns from the difference to its own virtual step by ``coach_rule``; after
    ``trials`` coached trials for a target, or when ``mode`` is changed, it leaves coached
    mode (the report's sign flip) and learns alone (``mode`` becomes learn). The rule's fields
    are parameters of their own names (``coaching.variant``, ``coaching.discount``, ...).
    """

    coach_rule: CoachRule = field(
        default_factory=CoachRule,
        metadata={PREFIX: "", DESCRIPTIONS: COACH_RULE_DESCRIPTIONS,
                  RANGES: {"discount": (0.0, 1.0)},
                  FIELD_CONSTRAINTS: {"variant": "one of " + ", ".join(COACH_VARIANTS)}})
    trials: int = param(20, "Coached trials per target, then the learner learns alone",
                        range=(1, COUNT_MAX))
    flip_at_release: bool = param(True, "On leaving coached mode turn negative weights "
                                  "positive by swapping increase/decrease (the policy stays)")
    max_steps: int = param(100, "Longest coached trial (steps); a coach that does not lead to "
                           "the target ends the trial here", range=(1, COUNT_MAX))
    coach_timeout_s: float = param(
        0.5, "Longest wait for a coach_command for the current state (s); then the coach "
        "counts as missing: the learner reports it and learns alone (ordinary rule)",
        range=(0.001, 60.0))
    hand_over_below: float = param(
        0.0, "The learner takes over in the same trial (ordinary rule, to the touch or the "
        "path-length limit; the coached learning kept) once the coach's step is shorter than "
        "this share of the step length (it arrived at its posture short of the target) or "
        "it led max_steps steps; 0: the report's, the coach leads to the end (max_steps "
        "ends the trial; 0.05 with target_mode field: docs/DECISIONS.md)", range=(0.0, 1.0))

    def __post_init__(self) -> None:
        if not isinstance(self.coach_rule, CoachRule):
            raise ConfigError(f"learner.coaching.coach_rule must be a CoachRule, got "
                              f"{self.coach_rule!r}")
        positive_int("learner.coaching.trials", self.trials, maximum=COUNT_MAX)
        if not isinstance(self.flip_at_release, bool):
            raise ConfigError("learner.coaching.flip_at_release must be true or false")
        positive_int("learner.coaching.max_steps", self.max_steps, maximum=COUNT_MAX)
        in_range("learner.coaching.coach_timeout_s", self.coach_timeout_s, 0.001, 60.0)
        in_range("learner.coaching.hand_over_below", self.hand_over_below, 0.0, 1.0)


_FIELD = target_field_kernels()
MEMORY_CELLS_MAX = 4_000_000
"""Cells the learner's memory of postures may have (64 bytes each)."""
FIELD_BOX_LOW = (-0.544, -0.922, 0.671)
FIELD_BOX_HIGH = (0.818, 0.128, 1.888)
"""The box of the packaged ARMAR-III hand's reach in base_link (m): the reachable hands of
``reach-rl generalize`` (experiments.generalize.target_box), rounded outward to the mm."""


@dataclass(frozen=True)
class LearnerFieldConfig:
    """The learner's ``target_mode: field``: one field of kernels over (the four arm
    parameters, the target), the same for every target (learners.target_field). Fixed at
    startup but for the coach's threshold."""

    count: int = param(_FIELD.count, "Kernels of the field over (posture, target); memory "
                       "is 80 bytes a kernel whatever the number of targets", read_only=True,
                       range=(1, COUNT_MAX))
    diameter_min: float = param(_FIELD.diameter_min, "Smallest kernel diameter (units, in "
                                "4 + 3 dimensions)", read_only=True, range=_UNITS)
    diameter_max: float = param(_FIELD.diameter_max, "Largest kernel diameter (units)",
                                read_only=True, range=_UNITS)
    box_low: tuple[float, float, float] = param(
        FIELD_BOX_LOW, "Lower corner of the box of targets in base_frame (m), mapped onto the "
        "field's target axes (a target outside it is learned with less help)", read_only=True,
        constraints="3 values", range=POSITION_RANGE_M)
    box_high: tuple[float, float, float] = param(
        FIELD_BOX_HIGH, "Upper corner of that box (m)", read_only=True,
        constraints="3 values", range=POSITION_RANGE_M)
    coach_below_familiarity: float = param(
        0.5, "In coached mode the coach leads a target only where less than this share of "
        "the field's kernels active at the start posture and that target hold learning (the "
        "field does not know the way from the start yet); 0: the coach never leads",
        range=(0.0, 1.0))
    memory_leads: bool = param(
        True, "A target's first trial is led by the memory of postures where it knows a way "
        "there: to the remembered posture nearest the start that touched it, or first to the "
        "one it plans (memory_plans); it leads as a coach would, and the learner takes over "
        "where the arm arrives without touching or is refused; false: the field alone "
        "(coached mode's coach where it may lead)")
    memory_plans: bool = param(
        True, "The memory plans a posture nearer the start from one hand model fitted to the "
        "postures it remembers (a polynomial in the four parameters; the joint limits it "
        "meets as refusals), and leads there first (on to the remembered touching posture "
        "where the arm refuses it or arrives without a touch); it plans also for a target no "
        "remembered posture touched, from the remembered hand nearest it (within 2 target "
        "radii); false: straight to a remembered touching posture only")
    memory_cell_m: float = param(
        0.02, "Cell of the memory of postures (m): per cell of the target box the posture "
        "nearest the start that put the hand there (64 bytes a cell, fixed: 14 MB with the "
        "packaged box)", read_only=True, range=(0.01, 1.0))

    def __post_init__(self) -> None:
        positive_int("learner.target_field.count", self.count, maximum=COUNT_MAX)
        in_range("learner.target_field.diameter_min", self.diameter_min, *_UNITS)
        in_range("learner.target_field.diameter_max", self.diameter_max, *_UNITS)
        if not 0 < self.diameter_min <= self.diameter_max:
            raise ConfigError(f"learner.target_field.diameter_min ({self.diameter_min}) must be "
                              f"positive and at most diameter_max ({self.diameter_max})")
        low = vector("learner.target_field.box_low", self.box_low, 3)
        high = vector("learner.target_field.box_high", self.box_high, 3)
        each_in_range("learner.target_field.box_low", low, *POSITION_RANGE_M)
        each_in_range("learner.target_field.box_high", high, *POSITION_RANGE_M)
        if not all(h > lo for lo, h in zip(low, high)):
            raise ConfigError(f"learner.target_field.box_high {high} must exceed box_low {low} on "
                              "every axis")
        object.__setattr__(self, "box_low", low)
        object.__setattr__(self, "box_high", high)
        in_range("learner.target_field.coach_below_familiarity", self.coach_below_familiarity,
                 0.0, 1.0)
        if not isinstance(self.memory_leads, bool):
            raise ConfigError("learner.target_field.memory_leads must be true or false")
        if not isinstance(self.memory_plans, bool):
            raise ConfigError("learner.target_field.memory_plans must be true or false")
        in_range("learner.target_field.memory_cell_m", self.memory_cell_m, 0.01, 1.0)
        if self.memory_cells > MEMORY_CELLS_MAX:
            raise ConfigError(
                f"learner.target_field: the memory of postures would have "
                f"{self.memory_cells:,} cells (the box in cells of memory_cell_m), above "
                f"{MEMORY_CELLS_MAX:,} (256 MB): raise memory_cell_m or shrink "
                "box_low/box_high")

    @property
    def memory_cells(self) -> int:
        """Cells of the memory of postures over the box."""
        return math.prod(math.ceil((high - low) / self.memory_cell_m)
                         for low, high in zip(self.box_low, self.box_high))

    def kernel_config(self, posture: KernelConfig) -> KernelConfig:
        """The field's kernels: the posture kernels' kind, with this count and these
        diameters."""
        return dataclasses.replace(posture, count=self.count, diameter_min=self.diameter_min,
                                   diameter_max=self.diameter_max)


@dataclass(frozen=True)
class LearnerNodeConfig:
    """The learner node: the paper's learner on a robot, over topics.

    The learning sections are the experiment's (parameters ``kernels.count``,
    ``action.step_length``, ``learning.learning_rate``, ``reward.structure``, ...), at the
    experiment defaults: one learner for experiments, nodes and coaching (docs/DECISIONS.md,
    point 1). The kernel layout and the seed are fixed at startup, everything else can change
    at run time.
    """

    seed: int = param(0, "Seed of the kernel layout and the random stream", read_only=True,
                      range=SEED_RANGE)
    mode: str = param("learn", "learn | exploit | idle", constraints="one of " + ", ".join(
        LEARNER_MODES))
    target_mode: str = param(
        "per_target", "per_target: the paper's learner, its own weights per target (from "
        "zero for a new one); field: one field over (posture, target) for every target, so a "
        "target never seen starts from what was learned for the others",
        constraints="one of " + ", ".join(TARGET_MODES), read_only=True)
    base_frame: str = param("base_link", "Frame target_pose must be given in (hand_pose's)")
    workspace_radius_m: float = param(
        WORKSPACE_RADIUS_M, "target_pose and hand_pose positions farther than this from the "
        "base_frame origin (m) are dropped with a warning", range=WORKSPACE_RANGE)
    shoulder_position: tuple[float, float, float] = param(
        SHOULDER_POSITION, "Shoulder centre in base_frame (m): a target farther than arm_reach_m "
        "from it is warned about as unreachable (and still learned for)", constraints="3 values",
        range=POSITION_RANGE_M)
    arm_reach_m: float = param(
        ARM_REACH_M, "Longest shoulder-to-hand distance of the arm (m; the coach's "
        "upper_arm_length + forearm_length); 0: no reachability warning", range=(0.0, 100.0))
    low_deg: tuple[float, float, float, float] = param(
        _ARMAR.low_deg, "Lower bounds of the four arm parameters (degrees), mapped onto kernel "
        "unit 0", read_only=True, constraints="4 values", range=ANGLE_DEG_RANGE)
    high_deg: tuple[float, float, float, float] = param(
        _ARMAR.high_deg, "Upper bounds of the four arm parameters (degrees), mapped onto kernel "
        "unit 10000", read_only=True, constraints="4 values", range=ANGLE_DEG_RANGE)
    start_deg: tuple[float, float, float, float] = param(
        _ARMAR.start_deg, "Posture every trial starts from (degrees)", constraints="4 values",
        range=ANGLE_DEG_RANGE)
    target_radius: float = param(_ARMAR.target_radius, "Radius of the target sphere (m)",
                                 range=(1e-4, 10.0))
    target_resolution: float = param(
        0.01, "Targets closer than this (m, per axis after rounding) count as the same "
        "target; another one starts learning with its own weights", range=(1e-6, 10.0))
    max_trials: int = param(0, "Trials per target, then the learner stops; 0: no limit",
                            range=COUNT_RANGE)
    step_timeout_s: float = param(
        2.0, "Longest wait for a state that changes, after a command or the arm's last motion "
        "(s, in the states' stamps); then the latest state counts (an arm that never moved: a "
        "retry). A slow arm in motion does not time out", range=(0.01, 600.0))
    settle_time_s: float = param(
        0.5, "An arm that moved and then stood still for this long (s, in its states' stamps) "
        "stopped short of the command (once the kinematics node has echoed an arrival: "
        "step_timeout_s, as a pause of its stream is no stall); the refusal echo is faster, "
        "this is for arms that stall", range=(0.0, 60.0))
    reach_tolerance_deg: float = param(
        0.5, "A command counts as reached within this (degrees, every parameter), once the arm "
        "is at rest there", range=(1e-6, 90.0))
    still_tolerance_deg: float = param(
        0.01, "Two successive states closer than this (degrees, every parameter) mean the arm "
        "is at rest; above the encoders' noise on a real arm", range=(0.0, 10.0))
    weights_dir: str = param(
        "", "Folder of every weights file of this learner (created on the first save); empty: "
        "<ROS_HOME or ~/.ros>/reach_rl_ros/<node namespace>/<node name>, e.g. "
        "~/.ros/reach_rl_ros/learner, so two learners never share a file by default",
        read_only=True)
    weights_file: str = param(
        "reach_rl_weights.npz", "Weights file of the save and load services: a plain file "
        "name in weights_dir (no path separators, no '..'); a symlink out of weights_dir is "
        "refused")
    load_on_start: bool = param(True, "Load weights_file at startup when it exists (resume)")
    autosave: bool = param(True, "Save weights_file after every trial")
    max_targets: int = param(
        64, "Targets whose weights stay in memory (the current one included; about 640 KiB "
        "each with 10000 kernels); the least recently used others are written to "
        "weights_dir/evicted and read back when their target returns", range=(1, 100_000))
    vector_field_every: int = param(1, "Publish learner/vector_field every this many trials; "
                                    "0: never", range=COUNT_RANGE)
    kernels: KernelConfig = field(
        default_factory=KernelConfig,
        metadata=_section("kernels", ("count", "diameter_min", "diameter_max", "space_size",
                                      "cell_size", "index", "activation", "sigma",
                                      "amplitude")))
    action: ActionConfig = field(default_factory=ActionConfig, metadata=_section("action"))
    learning: LearningConfig = field(default_factory=LearningConfig,
                                     metadata=_section("learning"))
    reward: RewardConfig = field(default_factory=lambda: RewardConfig(punishment_max=35.0),
                                 metadata=_section("reward"))
    path_limit: PathLimitConfig = field(default_factory=PathLimitConfig,
                                        metadata=_section("path_limit"))
    coaching: LearnerCoachingConfig = field(
        default_factory=LearnerCoachingConfig,
        metadata={ORDER: ("variant", "trials")})  # then the rule's other fields, as before
    target_field: LearnerFieldConfig = field(default_factory=LearnerFieldConfig)

    def __post_init__(self) -> None:
        positive_int("learner.seed", self.seed, *SEED_RANGE)
        choice("learner.mode", self.mode, LEARNER_MODES)
        choice("learner.target_mode", self.target_mode, TARGET_MODES)
        if self.target_mode == "field" and self.kernels.activation != "binary":
            # a ball's slice is a smaller ball; a Gaussian's is not the same Gaussian
            raise ConfigError("learner.target_mode field needs kernels.activation binary, "
                              f"got {self.kernels.activation!r}")
        if not isinstance(self.target_field, LearnerFieldConfig):
            raise ConfigError(f"learner.target_field must be a LearnerFieldConfig, got "
                              f"{self.target_field!r}")
        _text("learner.base_frame", self.base_frame)
        if not self.base_frame:
            raise ConfigError("learner.base_frame must not be empty")
        in_range("learner.workspace_radius_m", self.workspace_radius_m, *WORKSPACE_RANGE)
        shoulder = vector("learner.shoulder_position", self.shoulder_position, 3)
        each_in_range("learner.shoulder_position", shoulder, *POSITION_RANGE_M)
        object.__setattr__(self, "shoulder_position", shoulder)
        in_range("learner.arm_reach_m", self.arm_reach_m, 0.0, 100.0)
        bounds = Armar3Config(low_deg=self.low_deg, high_deg=self.high_deg,
                              start_deg=self.start_deg)  # the same rules as the environment's
        object.__setattr__(self, "low_deg", bounds.low_deg)
        object.__setattr__(self, "high_deg", bounds.high_deg)
        object.__setattr__(self, "start_deg", bounds.start_deg)
        in_range("learner.target_radius", self.target_radius, 1e-4, 10.0)
        if self.reward.structure == "C1" and self.reward.distance_offset <= self.target_radius:
            # C1's ramp rises to the touch reward at the target's surface (core.rewards)
            raise ConfigError(f"learner.reward.distance_offset ({self.reward.distance_offset}) "
                              f"must exceed target_radius ({self.target_radius}) for reward C1")
        in_range("learner.target_resolution", self.target_resolution, 1e-6, 10.0)
        positive_int("learner.max_trials", self.max_trials, *COUNT_RANGE)
        in_range("learner.step_timeout_s", self.step_timeout_s, 0.01, 600.0)
        in_range("learner.settle_time_s", self.settle_time_s, 0.0, 60.0)
        in_range("learner.reach_tolerance_deg", self.reach_tolerance_deg, 1e-6, 90.0)
        in_range("learner.still_tolerance_deg", self.still_tolerance_deg, 0.0, 10.0)
        _text("learner.weights_dir", self.weights_dir)
        file_name("learner.weights_file", self.weights_file)
        in_range("learner.max_targets", self.max_targets, 1, 100_000)
        positive_int("learner.max_targets", self.max_targets)
        for name in ("load_on_start", "autosave"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"learner.{name} must be true or false")
        positive_int("learner.vector_field_every", self.vector_field_every, *COUNT_RANGE)

    def bounds(self) -> Armar3Config:
        """The parameter box as the environment config (degrees ↔ kernel units)."""
        return Armar3Config(low_deg=self.low_deg, high_deg=self.high_deg,
                            start_deg=self.start_deg)


COACH_SOURCES = ("natural_posture", "policy")
"""natural_posture: steps toward the Soechting–Flanders posture for the target (a human-like
coach that needs no earlier learning); policy: a policy learned earlier (a weights file)."""


def _axis(name: str, value: Any) -> tuple[float, float, float]:
    axis = vector(name, value, 3)
    norm = math.sqrt(sum(v * v for v in axis))
    if abs(norm - 1.0) > 1e-6:
        raise ConfigError(f"{name} must be a unit vector, got {axis} (norm {norm:.6g})")
    each_in_range(name, axis, *UNIT_RANGE)
    return axis


@dataclass(frozen=True)
class CoachNodeConfig:
    """The coach node: the teacher's step in the four arm parameters for each new state.

    Defaults fit the packaged ARMAR-III right arm and the learner's defaults; ``low_deg``,
    ``high_deg``, ``step_length`` and ``target_resolution`` must be the learner's.
    """

    source: str = param("natural_posture", "natural_posture (steps toward the Soechting–"
                        "Flanders posture for the target) | policy (a weights file saved by an "
                        "earlier learning run)", constraints="one of " + ", ".join(COACH_SOURCES))
    weights_dir: str = param(
        "", "Folder of the policy source's weights file; empty: <ROS_HOME or ~/.ros>/"
        "reach_rl_ros/<node namespace>/<node name>, e.g. ~/.ros/reach_rl_ros/coach")
    weights_file: str = param(
        "reach_rl_teacher.npz", "Weights file of the policy source (the learner node writes "
        "one): a plain file name in weights_dir (no path separators, no '..')")
    seed: int = param(0, "Seed of the policy's random choices (where it knows no direction)",
                      read_only=True, range=SEED_RANGE)
    base_frame: str = param("base_link", "Frame target_pose must be given in")
    workspace_radius_m: float = param(
        WORKSPACE_RADIUS_M, "target_pose positions farther than this from the base_frame origin "
        "(m) are dropped with a warning", range=WORKSPACE_RANGE)
    low_deg: tuple[float, float, float, float] = param(
        _ARMAR.low_deg, "The learner's lower parameter bounds (degrees; kernel unit 0)",
        constraints="4 values", range=ANGLE_DEG_RANGE)
    high_deg: tuple[float, float, float, float] = param(
        _ARMAR.high_deg, "The learner's upper parameter bounds (degrees; kernel unit 10000)",
        constraints="4 values", range=ANGLE_DEG_RANGE)
    step_length: float = param(
        ActionConfig().step_length, "Length of the coach's step in kernel units (the "
        "learner's action.step_length)", range=(0.0, UNITS_PER_TURN))
    target_resolution: float = param(
        0.01, "The learner's target_resolution (m): the policy's weights for a target are "
        "looked up by the same rounding", range=(1e-6, 10.0))
    new_state_deg: float = param(
        0.01, "A state that differs from the last coached one by more than this (degrees, "
        "any parameter) is new and gets a coach_command at once", range=(0.0, 90.0))
    republish_s: float = param(
        0.2, "A state that stays gets its coach_command again after this long (s), so a "
        "learner that starts a trial there is not left waiting", range=(0.001, 60.0))
    shoulder_position: tuple[float, float, float] = param(
        SHOULDER_POSITION, "Shoulder centre in base_frame (m), the origin of the natural "
        "posture's target direction", constraints="3 values", range=POSITION_RANGE_M)
    lateral_axis: tuple[float, float, float] = param(
        REP103_OUTWARD["right"], "Shoulder frame x (outward) as a unit vector in base_frame",
        constraints="3 values", range=UNIT_RANGE)
    forward_axis: tuple[float, float, float] = param(
        REP103_FORWARD, "Shoulder frame y (forward) as a unit vector in base_frame",
        constraints="3 values", range=UNIT_RANGE)
    up_axis: tuple[float, float, float] = param(
        REP103_UP, "Shoulder frame z (up) as a unit vector in base_frame",
        constraints="3 values", range=UNIT_RANGE)
    upper_arm_length: float = param(UPPER_ARM_M, "Shoulder to elbow (m)", range=(1e-3, 10.0))
    forearm_length: float = param(FOREARM_M, "Elbow to hand (m), along the forearm",
                                  range=(1e-3, 10.0))
    posture_scale: float = param(
        0.0, "Arm scale of the Soechting–Flanders regression (its distances are a human "
        "arm's); 0: the scale whose posture puts the modelled hand nearest the target",
        range=(0.0, 100.0))

    def __post_init__(self) -> None:
        choice("coach.source", self.source, COACH_SOURCES)
        _text("coach.weights_dir", self.weights_dir)
        file_name("coach.weights_file", self.weights_file)
        positive_int("coach.seed", self.seed, *SEED_RANGE)
        _text("coach.base_frame", self.base_frame)
        if not self.base_frame:
            raise ConfigError("coach.base_frame must not be empty")
        in_range("coach.workspace_radius_m", self.workspace_radius_m, *WORKSPACE_RANGE)
        bounds = Armar3Config(low_deg=self.low_deg, high_deg=self.high_deg,
                              start_deg=self.low_deg)
        object.__setattr__(self, "low_deg", bounds.low_deg)
        object.__setattr__(self, "high_deg", bounds.high_deg)
        in_range("coach.step_length", self.step_length, 0.0, UNITS_PER_TURN, low_open=True)
        in_range("coach.target_resolution", self.target_resolution, 1e-6, 10.0)
        in_range("coach.new_state_deg", self.new_state_deg, 0.0, 90.0)
        in_range("coach.republish_s", self.republish_s, 0.001, 60.0)
        shoulder = vector("coach.shoulder_position", self.shoulder_position, 3)
        each_in_range("coach.shoulder_position", shoulder, *POSITION_RANGE_M)
        object.__setattr__(self, "shoulder_position", shoulder)
        axes = [_axis(f"coach.{n}", getattr(self, n))
                for n in ("lateral_axis", "forward_axis", "up_axis")]
        for n, a in zip(("lateral_axis", "forward_axis", "up_axis"), axes, strict=True):
            object.__setattr__(self, n, a)
        gram = [[sum(x * y for x, y in zip(a, b, strict=True)) for b in axes] for a in axes]
        if any(abs(gram[i][j] - (i == j)) > 1e-6 for i in range(3) for j in range(3)):
            raise ConfigError("coach.lateral_axis, forward_axis and up_axis must be orthonormal")
        in_range("coach.upper_arm_length", self.upper_arm_length, 1e-3, 10.0)
        in_range("coach.forearm_length", self.forearm_length, 1e-3, 10.0)
        in_range("coach.posture_scale", self.posture_scale, 0.0, 100.0)

    def bounds(self) -> Armar3Config:
        """The parameter box (degrees ↔ kernel units), as the learner's."""
        return Armar3Config(low_deg=self.low_deg, high_deg=self.high_deg,
                            start_deg=self.low_deg)


NODE_CONFIGS: dict[str, type] = {"arm_sim": ArmSimConfig, "kinematics": KinematicsNodeConfig,
                                 "learner": LearnerNodeConfig, "coach": CoachNodeConfig}
"""Node name → its config class (node name = executable name)."""

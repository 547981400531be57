"""Configuration dataclasses, one per component, validated on construction.

Every field here is mirrored one-to-one by a YAML parameter (see ``config/``) and by the
``--set section.field=value`` option of the ``reach-rl`` command. Invalid values raise
:class:`ConfigError` naming the offending field, so a typo never turns into a silent run.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach_rl_ros.config.validation import (
    ConfigError,
    choice,
    each_in_range,
    in_range,
    positive_int,
    vector,
)

UNITS_PER_TURN = 10000.0
"""The paper maps 0–360° of every angle onto 0–10000 kernel-space units."""

# Upper bounds of what used to be open-ended. ROS parameter ranges are closed, and a value no
# experiment needs (a 10⁹-step trial, 10⁹ kernels) only turns a typo into a hang or an
# exhausted memory. Each bound is far beyond the paper's and the report's values.
COUNT_MAX = 1_000_000
"""Kernels, retries, steps of a trial, trials: the paper uses at most 10000 and 1000."""
KERNEL_UNITS_MAX = 10 * UNITS_PER_TURN
"""Kernel space size, kernel diameters and σ (kernel units): ten turns of every angle."""
AMPLITUDE_MAX = 1000.0
"""A of the gaussian activation (the report uses 2.5)."""
REWARD_MAX = 1000.0
"""Rewards, punishments, slopes and gains (the paper's punishments are 1–100)."""
DISTANCE_MAX = 100.0
"""Reward distances (the paper's reaching space is 4 long)."""
SUCCESS_FACTOR_MAX = 100.0
"""Eq. 7's growth of the path limit after a success (the paper uses 2.5)."""
IK_MAX_ITERATIONS = 1000
"""Largest IK iteration budget: an unreachable request then costs 25–40 ms (docs/RELIABILITY.md);
the default 60 converges from a near seed in a few iterations."""
ANGLE_DEG_MAX = 360.0
"""Bound of configured postures and held joint angles (degrees, either sign): one turn."""


@dataclass(frozen=True)
class KernelConfig:
    """Binary spherical receptive fields in a cube of ``space_size`` units per axis."""

    count: int = 10000
    diameter_min: float = 1382.0
    diameter_max: float = 3358.0
    space_size: float = UNITS_PER_TURN
    cell_size: float = 2000.0
    """Edge of the grid cells used to find active kernels without testing all of them."""
    index: str = "grid"
    """grid: the cell index; brute_force: test every kernel (the reference; same results)."""
    activation: str = "binary"
    """binary: a kernel fires inside its sphere (the paper); gaussian: it fires at random with
    probability min(1, A·exp(−δ²/2σ²)) of the distance δ to its centre (the report)."""
    sigma: float = 283.0
    """σ of the gaussian activation (kernel units)."""
    amplitude: float = 2.5
    """A of the gaussian activation."""

    def __post_init__(self) -> None:
        positive_int("kernels.count", self.count, maximum=COUNT_MAX)
        choice("kernels.index", self.index, ("grid", "brute_force"))
        choice("kernels.activation", self.activation, ("binary", "gaussian"))
        in_range("kernels.sigma", self.sigma, 0.0, KERNEL_UNITS_MAX, low_open=True)
        in_range("kernels.amplitude", self.amplitude, 0.0, AMPLITUDE_MAX, low_open=True)
        in_range("kernels.space_size", self.space_size, 0.0, KERNEL_UNITS_MAX, low_open=True)
        in_range("kernels.diameter_min", self.diameter_min, 0.0, KERNEL_UNITS_MAX,
                 low_open=True)
        in_range("kernels.diameter_max", self.diameter_max, self.diameter_min, KERNEL_UNITS_MAX)
        in_range("kernels.cell_size", self.cell_size, self.space_size / 64, self.space_size)


@dataclass(frozen=True)
class ActionConfig:
    """Continuous action formation (eqs. 2–4), motor noise and constraint retry."""

    step_length: float = 400.0
    """Length of the normalised step in kernel units (on the paper arm 400 units = 14.4°)."""
    smoothing: float = 0.6
    """c of eq. 4: weight of the current step against the previous one."""
    noise_fraction: float = 0.07
    noise_model: str = "isotropic"
    """isotropic: Gaussian vector whose mean norm is noise_fraction of the step;
    per_component: each component gets noise_fraction of its own amplitude."""
    smooth_with: str = "executed"
    """Which step eq. 4 remembers: the executed one (after noise and retry) or the intended one."""
    max_retries: int = 1000

    def __post_init__(self) -> None:
        in_range("action.step_length", self.step_length, 0.0, UNITS_PER_TURN, low_open=True)
        in_range("action.smoothing", self.smoothing, 0.0, 1.0, low_open=True)
        in_range("action.noise_fraction", self.noise_fraction, 0.0, 1.0)
        choice("action.noise_model", self.noise_model, ("isotropic", "per_component"))
        choice("action.smooth_with", self.smooth_with, ("executed", "intended"))
        positive_int("action.max_retries", self.max_retries, maximum=COUNT_MAX)


@dataclass(frozen=True)
class LearningConfig:
    """The eq. 5 update."""

    learning_rate: float = 0.97
    """μ of eq. 5, which asks for μ < 1; at 1 each taken unit becomes its latest target."""
    discount: float = 0.4
    """γ of eq. 5 (γ < 1): the weight of Q(s′) of the unit that drove each angle."""
    update_rule: str = "per_kernel"
    """per_kernel: eq. 5 as printed (each active kernel moves by its own θᵏ);
    mean: every active kernel moves by the error of the mean Q(s) (linear-FA gradient)."""
    bootstrap_at_touch: bool = False
    """Whether the touching step still adds γ·Q(s′); off treats the touch as terminal."""

    def __post_init__(self) -> None:
        in_range("learning.learning_rate", self.learning_rate, 0.0, 1.0, low_open=True)
        in_range("learning.discount", self.discount, 0.0, 1.0, high_open=True)
        choice("learning.update_rule", self.update_rule, ("per_kernel", "mean"))
        if not isinstance(self.bootstrap_at_touch, bool):
            raise ConfigError(f"learning.bootstrap_at_touch must be true or false, got "
                              f"{self.bootstrap_at_touch!r}")


REWARD_STRUCTURES = ("A", "B", "C", "D", "D_const", "D_away", "E", "C1", "C2")
"""C1 and C2 last: the compiled engine indexes the others (core.rewards.resolve_reward maps
both to C before a learner runs)."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward structures A–E and the constraint punishment (paper §2.2.1, Figs. 3, 5, 6)."""

    structure: str = "D"
    slope: float = 0.25
    """Distance reward r = slope·max(0, distance_offset − x); Fig. 5's values fix the offset 3."""
    distance_offset: float = 3.0
    touch_reward: float = 1.0
    touch_bonus: bool = True
    """Whether touching pays touch_reward (off: the structure's own reward, Fig. 5 C's first
    column). Structure B never pays it."""
    constant_reward: float = 0.3
    """The reward of every approaching step in the D_const variant."""
    away_threshold: float = 0.0
    """D_away punishes a step that increases the distance by more than this."""
    differential_gain: float = 5.0
    """E: r = clip(gain·(x − x′)/x₀, 0, 1), x₀ the start distance."""
    punishment_max: float = 0.0
    """Constraint punishment at a border (0 switches it off); the paper uses 1–100."""
    punishment_zone: float = 0.05
    """Fraction of the field width from a border at which the punishment starts (1/20)."""
    punishment_mode: str = "per_angle"
    """per_angle: each angle's units get r − p_j for its own border; shared: all get r − max p_j."""

    def __post_init__(self) -> None:
        choice("reward.structure", self.structure, REWARD_STRUCTURES)
        in_range("reward.slope", self.slope, 0.0, REWARD_MAX)
        in_range("reward.distance_offset", self.distance_offset, 0.0, DISTANCE_MAX)
        in_range("reward.touch_reward", self.touch_reward, 0.0, REWARD_MAX)
        if not isinstance(self.touch_bonus, bool):
            raise ConfigError(f"reward.touch_bonus must be true or false, got {self.touch_bonus!r}")
        in_range("reward.constant_reward", self.constant_reward, 0.0, REWARD_MAX)
        in_range("reward.away_threshold", self.away_threshold, 0.0, DISTANCE_MAX)
        in_range("reward.differential_gain", self.differential_gain, 0.0, REWARD_MAX)
        in_range("reward.punishment_max", self.punishment_max, 0.0, REWARD_MAX)
        in_range("reward.punishment_zone", self.punishment_zone, 0.0, 0.5, low_open=True)
        choice("reward.punishment_mode", self.punishment_mode, ("per_angle", "shared"))


@dataclass(frozen=True)
class PathLimitConfig:
    """The variable path-length limit of eq. 7 and the undo of failed trials."""

    initial: int = 1000
    success_factor: float = 2.5
    failure_increment: int = 20
    undo_failed: bool = True
    undo_keeps_decreases: bool = False
    """Ours, not the paper's: the undo of a failed trial restores only the weights the trial
    raised and keeps those it lowered, so a failure still remembers which steps did not pay
    (a loop's units are not raised for good). Acts only with ``undo_failed``."""
    fixed: bool = False
    """Keep the limit at ``initial`` (the coaching report's 300-step trials) instead of eq. 7."""

    def __post_init__(self) -> None:
        positive_int("path_limit.initial", self.initial, maximum=COUNT_MAX)
        in_range("path_limit.success_factor", self.success_factor, 1.0, SUCCESS_FACTOR_MAX)
        positive_int("path_limit.failure_increment", self.failure_increment, minimum=0,
                     maximum=COUNT_MAX)
        if not isinstance(self.undo_failed, bool):
            raise ConfigError("path_limit.undo_failed must be true or false")
        if not isinstance(self.undo_keeps_decreases, bool):
            raise ConfigError("path_limit.undo_keeps_decreases must be true or false")
        if not isinstance(self.fixed, bool):
            raise ConfigError("path_limit.fixed must be true or false")


def _deg_to_units(values: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(v / 360.0 * UNITS_PER_TURN for v in values)


@dataclass(frozen=True)
class PaperArmConfig:
    """The paper's two-segment arm: azimuth and elevation per joint, 0–360° each."""

    segment_lengths: tuple[float, float] = (1.0, 1.0)
    start_deg: tuple[float, float, float, float] = (200.0, 200.0, 200.0, 200.0)
    """Start posture (α1, φ1, α2, φ2) in degrees."""
    target: tuple[float, float, float] = (0.3, 1.2, 0.9)
    target_radius: float = 0.42
    touch_detection: str = "endpoint"
    """endpoint: the hand is inside the sphere after a step; swept: the straight hand path of
    the step crosses the sphere."""

    def __post_init__(self) -> None:
        lengths = vector("paper_arm.segment_lengths", self.segment_lengths, 2)
        for i, v in enumerate(lengths):
            in_range(f"paper_arm.segment_lengths[{i}]", v, 0.0, math.inf, low_open=True)
        start = vector("paper_arm.start_deg", self.start_deg, 4)
        for i, v in enumerate(start):
            in_range(f"paper_arm.start_deg[{i}]", v, 0.0, 360.0)
        target = vector("paper_arm.target", self.target, 3)
        object.__setattr__(self, "segment_lengths", lengths)
        object.__setattr__(self, "start_deg", start)
        object.__setattr__(self, "target", target)
        in_range("paper_arm.target_radius", self.target_radius, 0.0, math.inf, low_open=True)
        choice("paper_arm.touch_detection", self.touch_detection, ("endpoint", "swept"))

    @property
    def start_units(self) -> tuple[float, ...]:
        return _deg_to_units(self.start_deg)


def _name_list(name: str, value: Any, length: int) -> tuple[str, ...]:
    if isinstance(value, str) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(f"{name} must be a list of {length} non-empty names, got {value!r}")
    items = tuple(value)
    if len(items) != length:
        raise ConfigError(f"{name} must have {length} names, got {len(items)}")
    if len(set(items)) != length:
        raise ConfigError(f"{name} must not repeat a name, got {items!r}")
    return items


ARMAR3_SIDES = ("right", "left")
ENVIRONMENTS = ("paper-arm", "armar3", "arena2d")
ENGINES = ("auto", "numpy", "compiled")


REP103_FORWARD = (1.0, 0.0, 0.0)
REP103_UP = (0.0, 0.0, 1.0)
REP103_OUTWARD = {"right": (0.0, -1.0, 0.0), "left": (0.0, 1.0, 0.0)}
"""Each arm's lateral (outward) direction in a REP 103 base frame: x forward, y left, z up."""


def armar3_joint_names(side: str) -> tuple[str, ...]:
    """The seven arm joints of urdf/armar3.urdf: 3 shoulder, 2 elbow, 2 wrist."""
    return tuple(f"{side}_{part}_joint" for part in (
        "shoulder_1", "shoulder_2", "upperarm", "elbow", "underarm", "wrist_1", "wrist_2"))


@dataclass(frozen=True)
class ArmKinematicsConfig:
    """Which joints and frames of a URDF make the arm, and how its IK is solved.

    The first four ``joints`` (three shoulder joints and elbow flexion) are solved for the
    four Soechting–Flanders parameters; the last three (forearm roll and two wrist joints)
    are held at ``held_joints_deg``. Every other joint of the model is locked at zero. The
    parameters live in a shoulder-centred frame given by three axes in the base frame; the
    defaults are the right arm's in REP 103 (x forward, y left, z up: outward is −y).
    """

    joints: tuple[str, ...] = armar3_joint_names("right")
    base_frame: str = "base_link"
    shoulder_frame: str = "right_shoulder"
    elbow_frame: str = "right_elbow"
    wrist_frame: str = "right_wrist_center"
    tcp_frame: str = "right_tcp"
    lateral_axis: tuple[float, float, float] = REP103_OUTWARD["right"]
    forward_axis: tuple[float, float, float] = REP103_FORWARD
    up_axis: tuple[float, float, float] = REP103_UP
    held_joints_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ik_tolerance_m: float = 1e-9
    """The damped least-squares iteration stops when elbow and wrist are this close."""
    reach_tolerance_m: float = 1e-5
    """A solution farther than this from the requested elbow/wrist points is unreachable."""
    ik_max_iterations: int = 60
    """Iteration budget from the warm-start seed (at most :data:`IK_MAX_ITERATIONS`)."""
    ik_damping: float = 1e-4
    """Levenberg damping λ (metres): keeps steps finite near singular postures."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", _name_list("kinematics.joints", self.joints, 7))
        for name in ("base_frame", "shoulder_frame", "elbow_frame", "wrist_frame", "tcp_frame"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"kinematics.{name} must be a non-empty frame name")
        axes = []
        for name in ("lateral_axis", "forward_axis", "up_axis"):
            items = vector(f"kinematics.{name}", getattr(self, name), 3)
            axis = np.asarray(items)
            if not math.isclose(float(np.linalg.norm(axis)), 1.0, abs_tol=1e-6):
                raise ConfigError(f"kinematics.{name} must be a unit vector, got {axis}")
            each_in_range(f"kinematics.{name}", items, -1.0, 1.0)
            object.__setattr__(self, name, tuple(float(v) for v in axis))
            axes.append(axis)
        gram = np.array(axes) @ np.array(axes).T
        if not np.allclose(gram, np.eye(3), atol=1e-6):
            raise ConfigError("kinematics lateral, forward and up axes must be orthogonal")
        held = vector("kinematics.held_joints_deg", self.held_joints_deg, 3)
        each_in_range("kinematics.held_joints_deg", held, -ANGLE_DEG_MAX, ANGLE_DEG_MAX)
        object.__setattr__(self, "held_joints_deg", held)
        in_range("kinematics.ik_tolerance_m", self.ik_tolerance_m, 0.0, 1.0, low_open=True)
        in_range("kinematics.reach_tolerance_m", self.reach_tolerance_m, self.ik_tolerance_m,
                  1.0)
        positive_int("kinematics.ik_max_iterations", self.ik_max_iterations,
                     maximum=IK_MAX_ITERATIONS)
        in_range("kinematics.ik_damping", self.ik_damping, 0.0, 1.0, low_open=True)

    @classmethod
    def armar3(cls, side: str = "right",
               held_joints_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
               ) -> ArmKinematicsConfig:
        """One arm of urdf/armar3.urdf; the left arm mirrors the right (lateral is +y)."""
        choice("side", side, ARMAR3_SIDES)
        return cls(joints=armar3_joint_names(side), shoulder_frame=f"{side}_shoulder",
                   elbow_frame=f"{side}_elbow", wrist_frame=f"{side}_wrist_center",
                   tcp_frame=f"{side}_tcp",
                   lateral_axis=REP103_OUTWARD[side],
                   held_joints_deg=held_joints_deg)


@dataclass(frozen=True)
class Armar3Config:
    """The ARMAR-III arm: the learner's four parameters within degree bounds, the TCP as hand.

    Each parameter's [low, high] maps onto the 0–10000 kernel units, as the paper maps
    0–360°. Postures the joint limits cannot realise are constraints like the box borders
    (random retry); the optional joint-limit punishment rises near the limits.
    """

    side: str = "right"
    urdf: str = ""
    """A URDF path; empty: the packaged model (reach_rl_ros.robot.armar3_urdf)."""
    low_deg: tuple[float, float, float, float] = (0.0, -30.0, 0.0, -120.0)
    """Lower bounds of (upper-arm elevation, upper-arm yaw, forearm elevation, forearm yaw)."""
    high_deg: tuple[float, float, float, float] = (120.0, 180.0, 180.0, 180.0)
    start_deg: tuple[float, float, float, float] = (15.0, 75.0, 90.0, 0.0)
    """Arm hanging, forearm forward: near the robot's zero pose."""
    target: tuple[float, float, float] = (0.62, -0.30, 1.40)
    """Target centre in base_link (metres, REP 103): about half a metre ahead of the right
    shoulder, a little outward of it."""
    target_radius: float = 0.08
    held_joints_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Forearm roll and the two wrist joints (they do not move the wrist centre)."""
    touch_detection: str = "endpoint"
    limit_punishment_max: float = 0.0
    """Punishment at a joint limit, shared by the four units (0: off)."""
    limit_zone: float = 0.05
    """The joint-limit punishment starts this fraction of a joint's range from its limit."""

    def __post_init__(self) -> None:
        choice("armar3.side", self.side, ARMAR3_SIDES)
        if not isinstance(self.urdf, str):
            raise ConfigError(f"armar3.urdf must be a path or empty, got {self.urdf!r}")
        low = vector("armar3.low_deg", self.low_deg, 4)
        high = vector("armar3.high_deg", self.high_deg, 4)
        start = vector("armar3.start_deg", self.start_deg, 4)
        for name, values in (("low_deg", low), ("high_deg", high), ("start_deg", start)):
            each_in_range(f"armar3.{name}", values, -ANGLE_DEG_MAX, ANGLE_DEG_MAX)
        for i in range(4):
            if not low[i] < high[i]:
                raise ConfigError(f"armar3.low_deg[{i}] must be below high_deg[{i}]")
            if high[i] - low[i] > 360.0:
                raise ConfigError(f"armar3 bounds of parameter {i} span more than 360°")
            if not low[i] <= start[i] <= high[i]:
                raise ConfigError(f"armar3.start_deg[{i}] = {start[i]} is outside "
                                  f"[{low[i]}, {high[i]}]")
        for i in (0, 2):
            if low[i] < 0.0 or high[i] > 180.0:
                raise ConfigError(f"armar3 elevation bounds of parameter {i} must lie in "
                                  "[0, 180]")
        object.__setattr__(self, "low_deg", low)
        object.__setattr__(self, "high_deg", high)
        object.__setattr__(self, "start_deg", start)
        object.__setattr__(self, "target", vector("armar3.target", self.target, 3))
        object.__setattr__(self, "held_joints_deg",
                           vector("armar3.held_joints_deg", self.held_joints_deg, 3))
        in_range("armar3.target_radius", self.target_radius, 0.0, math.inf, low_open=True)
        choice("armar3.touch_detection", self.touch_detection, ("endpoint", "swept"))
        in_range("armar3.limit_punishment_max", self.limit_punishment_max, 0.0, 1000.0)
        in_range("armar3.limit_zone", self.limit_zone, 0.0, 0.5, low_open=True)

    def kinematics(self) -> ArmKinematicsConfig:
        return ArmKinematicsConfig.armar3(self.side, self.held_joints_deg)

    def to_units(self, degrees: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low_deg), np.asarray(self.high_deg)
        return (np.asarray(degrees, dtype=float) - low) / (high - low) * UNITS_PER_TURN

    def to_degrees(self, units: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low_deg), np.asarray(self.high_deg)
        return low + np.asarray(units, dtype=float) / UNITS_PER_TURN * (high - low)

    def step_to_units(self, degrees: np.ndarray) -> np.ndarray:
        """A change of the parameters (degrees) in kernel units (no offset, unlike a posture)."""
        span = np.asarray(self.high_deg) - np.asarray(self.low_deg)
        return np.asarray(degrees, dtype=float) / span * UNITS_PER_TURN

    def step_to_degrees(self, units: np.ndarray) -> np.ndarray:
        """A change in kernel units as degrees of the parameters."""
        span = np.asarray(self.high_deg) - np.asarray(self.low_deg)
        return np.asarray(units, dtype=float) / UNITS_PER_TURN * span


@dataclass(frozen=True)
class ArenaConfig:
    """The coaching report's 2-D navigation arena: 10000 × 10000 units, a square goal."""

    start: tuple[float, float] = (1000.0, 5000.0)
    goal_centre: tuple[float, float] = (7500.0, 7500.0)
    goal_side: float = 1000.0
    units_per_length: float = 2500.0
    """Distances for the rewards are in arena units / this (10000 units = 4.0, the paper's
    reaching-space size, so reward D's offset of 3 fits as there)."""

    def __post_init__(self) -> None:
        start = vector("arena.start", self.start, 2)
        goal = vector("arena.goal_centre", self.goal_centre, 2)
        for name, point in (("start", start), ("goal_centre", goal)):
            for i, v in enumerate(point):
                in_range(f"arena.{name}[{i}]", v, 0.0, UNITS_PER_TURN)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal_centre", goal)
        in_range("arena.goal_side", self.goal_side, 0.0, UNITS_PER_TURN, low_open=True)
        in_range("arena.units_per_length", self.units_per_length, 0.0, math.inf, low_open=True)


@dataclass(frozen=True)
class ProtocolConfig:
    """The paper's protocol: training trials, then test trials, N repeats."""

    train_trials: int = 20
    test_trials: int = 100
    repeats: int = 50
    seed: int = 0
    learn_during_test: bool = True
    """The paper's wording suggests learning goes on during the 100 test trials."""
    engine: str = "auto"
    """How the trial loop runs; never what it computes. numpy: the lock-stepped numpy loop;
    compiled: the same loop compiled with numba (reach_rl_ros.learners.compiled; bit-identical,
    11–13× faster for a whole condition); auto: compiled where numba is installed and the
    run is supported."""

    def __post_init__(self) -> None:
        positive_int("protocol.train_trials", self.train_trials, minimum=0)
        positive_int("protocol.test_trials", self.test_trials, minimum=0)
        if self.train_trials + self.test_trials == 0:
            raise ConfigError("protocol: train_trials + test_trials must be at least 1")
        positive_int("protocol.repeats", self.repeats)
        positive_int("protocol.seed", self.seed, minimum=0)
        if not isinstance(self.learn_during_test, bool):
            raise ConfigError("protocol.learn_during_test must be true or false")
        choice("protocol.engine", self.engine, ENGINES)


def target_field_kernels() -> KernelConfig:
    """The field over (posture, target) of ``reach-rl generalize`` and of the learner node's
    ``target_mode: field``: 100 000 kernels in 4 + 3 dimensions, 4000–7000 units across."""
    return KernelConfig(count=100_000, diameter_min=4000.0, diameter_max=7000.0)


@dataclass(frozen=True)
class GeneralizeConfig:
    """``reach-rl generalize``: learn some targets on one field over (posture, target), then
    meet held-out targets never trained on (learners.target_field)."""

    train_targets: int = 20
    trials_per_target: int = 20
    test_targets: int = 20
    test_trials: int = 5
    """Trials on each held-out target, the first of which is the one that counts."""
    field: KernelConfig = field(default_factory=target_field_kernels)
    """The field's kernels, in 4 + 3 dimensions: 100 000 of diameter 4000–7000 units, so
    that one target's slice holds about as many kernels as the paper's posture field."""
    min_start_distance: float = 0.25
    """Targets closer than this (metres) to the hand at the start are not drawn, nor any that
    the hand at the start touches (within the target radius): they would say nothing."""
    coach_below_familiarity: float = 0.5
    """field_coached_where_unknown: the natural-posture coach leads a held-out target's first
    trial when the field's familiarity there (the share of its kernels at the start posture
    and that target holding learning: the learner node's ``target_field``
    ``coach_below_familiarity``) is below this; at or above it the field goes alone."""
    nearest_trained: bool = False
    """Also the second candidate, transfer from a learned neighbour: a per-target learner
    (the paper's) trained on each training target, and each held-out target met by one that
    starts from the weights of the nearest of them (one layout for all; memory: one
    learner's weights per training target, fixed by the training set)."""
    coach_arrived: float = 0.05
    """The coach has arrived at its posture (and the learner takes over) when its step is
    shorter than this share of the step length: its steps shrink toward the posture, and the
    motor noise keeps the arm from landing on it exactly."""
    memory_cell: float = 0.25
    """field_remembered: the posture memory's cell, as a share of the target radius, over
    the target box; per cell it keeps the visited posture nearest to the start
    (learners.posture_memory). On ARMAR-III (radius 8 cm) 2 cm cells."""
    memory_touch_share: float = 1.0
    """field_remembered: a remembered hand touches a target within this share of the target
    radius (1: it touched it; a pilot of 3 seeds x 10 targets gave 70.0 % of first trials
    within 1.5 x the shortest at 1, 66.7 % at 0.9 and 46.7 % at 0.6: docs/DECISIONS.md)."""
    memory_plans: bool = True
    """field_remembered: the memory plans a goal posture nearer the start from a hand model
    fitted to its remembered postures, and leads there first (then to the remembered
    touching posture, where the arm refuses the planned one or arrives without a touch);
    false: straight to the remembered touching posture (learners.posture_memory)."""
    memory_feasibility: bool = True
    """field_remembered: the plan asks the environment which postures the arm can take (its
    ``feasible``: on ARMAR-III the joint limits) and keeps to them; false: it plans without
    the limits, as the learner node over ROS does, and the lead meets them as refusals."""

    def __post_init__(self) -> None:
        positive_int("generalize.train_targets", self.train_targets, minimum=0)
        positive_int("generalize.trials_per_target", self.trials_per_target)
        positive_int("generalize.test_targets", self.test_targets)
        positive_int("generalize.test_trials", self.test_trials)
        in_range("generalize.min_start_distance", self.min_start_distance, 0.0, DISTANCE_MAX)
        in_range("generalize.coach_below_familiarity", self.coach_below_familiarity, 0.0, 1.0)
        in_range("generalize.coach_arrived", self.coach_arrived, 0.0, 1.0, low_open=True)
        in_range("generalize.memory_cell", self.memory_cell, 0.0, 1.0, low_open=True)
        in_range("generalize.memory_touch_share", self.memory_touch_share, 0.0, 1.0,
                 low_open=True)
        if not isinstance(self.nearest_trained, bool):
            raise ConfigError("generalize.nearest_trained must be true or false")
        if not isinstance(self.memory_plans, bool):
            raise ConfigError("generalize.memory_plans must be true or false")
        if not isinstance(self.memory_feasibility, bool):
            raise ConfigError("generalize.memory_feasibility must be true or false")


BACKENDS = ("pool", "ray")


@dataclass(frozen=True)
class BackendConfig:
    """Where the repeats of a condition run; never what they compute (each repeat is seeded
    on its own, so every backend and job count gives the same runs)."""

    kind: str = "pool"
    """pool: a process pool on this machine; ray: Ray tasks on a local instance or a cluster."""
    jobs: int = 1
    """pool: worker processes; ray: the tasks a condition is split into (0: one per CPU of
    the Ray cluster) and, for a local instance, its CPUs."""
    address: str = ""
    """ray only: a running cluster ("auto", or host:port of its head, as `ray start --head`
    prints); empty: a local instance for this command (or RAY_ADDRESS when set)."""
    max_retries: int = 3
    """ray only: how often a task whose worker died is run again (the same seeds, so the
    same result)."""

    def __post_init__(self) -> None:
        choice("backend.kind", self.kind, BACKENDS)
        positive_int("backend.jobs", self.jobs, minimum=0 if self.kind == "ray" else 1,
                     maximum=COUNT_MAX)
        if not isinstance(self.address, str):
            raise ConfigError(f"backend.address must be text, got {self.address!r}")
        if self.address and self.kind != "ray":
            raise ConfigError("backend.address is for the ray backend (--backend ray)")
        positive_int("backend.max_retries", self.max_retries, minimum=0, maximum=100)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything one condition of an experiment needs."""

    env: str = "paper-arm"
    kernels: KernelConfig = field(default_factory=KernelConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    learning: LearningConfig = field(default_factory=LearningConfig)
    reward: RewardConfig = field(default_factory=lambda: RewardConfig(punishment_max=35.0))
    path_limit: PathLimitConfig = field(default_factory=PathLimitConfig)
    paper_arm: PaperArmConfig = field(default_factory=PaperArmConfig)
    armar3: Armar3Config = field(default_factory=Armar3Config)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)

    def __post_init__(self) -> None:
        choice("env", self.env, ENVIRONMENTS)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        """Build from nested plain data (JSON/YAML), rejecting unknown keys by name."""
        sections = {f.name: f for f in dataclasses.fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in sections:
                raise ConfigError(f"unknown config section {key!r}; known: {', '.join(sections)}")
            default = getattr(cls(), key)
            if dataclasses.is_dataclass(default):
                if not isinstance(value, dict):
                    raise ConfigError(f"{key} must be a mapping, got {value!r}")
                kwargs[key] = _build_section(default, key, value)
            else:
                kwargs[key] = value
        return cls(**kwargs)

    def with_overrides(self, overrides: dict[str, Any]) -> ExperimentConfig:
        """Return a copy with ``{"section.field": value}`` overrides applied."""
        data = self.to_dict()
        for dotted, value in overrides.items():
            parts = dotted.split(".")
            if len(parts) == 1 and parts[0] in data and not isinstance(data[parts[0]], dict):
                data[parts[0]] = value
                continue
            if len(parts) != 2 or parts[0] not in data or not isinstance(data[parts[0]], dict):
                raise ConfigError(f"unknown setting {dotted!r}; use section.field, e.g. "
                                  "reward.structure")
            section, name = parts
            if name not in data[section]:
                raise ConfigError(f"unknown setting {dotted!r}; {section} has "
                                  f"{', '.join(data[section])}")
            data[section][name] = value
        return ExperimentConfig.from_dict(data)


def _build_section(default: Any, section: str, values: dict[str, Any]) -> Any:
    """The experiment's default section with ``values`` replaced (unknown keys are errors)."""
    names = {f.name for f in dataclasses.fields(default)}
    for key in values:
        if key not in names:
            raise ConfigError(f"unknown setting {section}.{key}; known: {', '.join(sorted(names))}")
    return dataclasses.replace(default, **values)


def parse_value(text: str) -> Any:
    """Parse a ``--set`` value: numbers, booleans, comma lists, else the string itself."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if "," in text:
        return [parse_value(part) for part in text.split(",")]
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            continue
    return text

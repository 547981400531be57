"""The arm simulator's motion model, and reading joint states by name (numpy only).

The arm_sim node stands in for ros2_control's forward_command_controller and
joint_state_broadcaster; everything it decides lives here so that it is testable without ROS:
which URDF joints move (:func:`parse_urdf_joints`), how a command in the controller's joint
order becomes a goal inside the limits (:meth:`JointMotion.command`), and how positions move
toward that goal at a top speed (:meth:`JointMotion.advance`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
"""1-DoF joint types a position controller commands (floating and planar joints are not)."""


class InputError(ValueError):
    """A message field that cannot be used: ``field`` names it (``name``, ``position``, ...)
    and ``kind`` what is wrong with it (``length``, ``finite``, ``missing``, ...), so a node
    can throttle its warnings per field and problem."""

    def __init__(self, field: str, kind: str, text: str) -> None:
        super().__init__(text)
        self.field = field
        self.kind = kind


@dataclass(frozen=True)
class UrdfJoint:
    """One movable joint of a URDF: name, type, position limits (±inf if unbounded) and the
    velocity limit (rad/s or m/s; inf when the URDF gives none)."""

    name: str
    type: str
    lower: float
    upper: float
    velocity: float = math.inf


def parse_urdf_joints(urdf_xml: str) -> tuple[UrdfJoint, ...]:
    """The movable 1-DoF joints of a URDF, in document order.

    Mimic joints are left out: they follow another joint and cannot be commanded (and
    robot_state_publisher computes them itself). Raises ValueError on malformed URDF.
    """
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as exc:
        raise ValueError(f"could not parse the URDF: {exc}") from exc
    if root.tag != "robot":
        raise ValueError(f"not a URDF: the root element is <{root.tag}>, not <robot>")
    joints: list[UrdfJoint] = []
    for element in root.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        if not name:
            raise ValueError("a URDF <joint> has no name")
        if kind not in MOVABLE_TYPES or element.find("mimic") is not None:
            continue
        limit = element.find("limit")
        velocity = math.inf
        if limit is not None and limit.get("velocity") is not None:
            try:
                velocity = float(limit.get("velocity", ""))
            except ValueError as exc:
                raise ValueError(f"joint {name}: velocity limit is not a number: {exc}") from exc
            if not velocity > 0.0:  # 0 or negative (or NaN): no motion allowed is no model
                raise ValueError(f"joint {name}: velocity limit {velocity} is not > 0")
        if kind == "continuous":
            lower, upper = -math.inf, math.inf
        elif limit is None:
            raise ValueError(f"{kind} joint {name} has no <limit> (URDF requires one)")
        else:
            try:
                lower = float(limit.get("lower", "0"))
                upper = float(limit.get("upper", "0"))
            except ValueError as exc:
                raise ValueError(f"joint {name}: limits are not numbers: {exc}") from exc
            if not (math.isfinite(lower) and math.isfinite(upper) and lower <= upper):
                raise ValueError(f"joint {name}: limits [{lower}, {upper}] are not a range")
        joints.append(UrdfJoint(name, kind, lower, upper, velocity))
    names = [j.name for j in joints]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"URDF joints are repeated: {', '.join(repeated)}")
    return tuple(joints)


@dataclass(frozen=True)
class Clamped:
    """A commanded value that lay beyond a joint limit and was replaced by the limit."""

    joint: str
    requested: float
    limit: float
    unit: str = "rad"
    """rad for revolute joints, m for prismatic ones."""

    @property
    def excess(self) -> float:
        """How far beyond the limit the request was (positive above, negative below)."""
        return self.requested - self.limit

    def describe(self) -> str:
        side = "upper" if self.excess > 0 else "lower"
        by = f"{abs(self.excess):.4f} {self.unit}"
        if self.unit == "rad":
            by += f" ({math.degrees(abs(self.excess)):.2f}°)"
        return (f"{self.joint}: {self.requested:.4f} {self.unit} is {by} beyond its {side} "
                f"limit {self.limit:.4f}; clamped")


class JointMotion:
    """Positions of all movable joints, a goal set by commands, and a top joint speed.

    A command names only the ``commanded`` joints (in that order, like a forward position
    controller's ``joints``); the others keep their positions. All joints move on a straight
    line in joint space and arrive together, none faster than its speed limit: ``max_speed``
    (rad/s or m/s; 0: none) and, with ``speed_limits`` (one per joint, e.g. the URDF
    velocity limits of :func:`urdf_speed_limits`; inf: none), its own. Without any finite
    limit the goal is reached at once.
    """

    def __init__(self, joints: Sequence[UrdfJoint], commanded: Sequence[str],
                 initial: Sequence[float] | None = None, max_speed: float = 0.0,
                 speed_limits: Sequence[float] | None = None) -> None:
        self.joints = tuple(joints)
        self.names: tuple[str, ...] = tuple(j.name for j in self.joints)
        if not self.names:
            raise ValueError("the URDF has no movable joints")
        index = {name: i for i, name in enumerate(self.names)}
        unknown = [name for name in commanded if name not in index]
        if unknown:
            raise ValueError(f"commanded joints not in the URDF: {', '.join(unknown)}; it has "
                             f"{', '.join(self.names)}")
        if len(set(commanded)) != len(commanded) or not commanded:
            raise ValueError(f"commanded joints must be distinct and not empty: {commanded!r}")
        self.commanded: tuple[str, ...] = tuple(commanded)
        self._index = np.array([index[name] for name in self.commanded])
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        start = np.zeros(len(self.names)) if initial is None or len(initial) == 0 else \
            self._checked(initial, self.names, "initial positions")
        self.initial_clamps = self._clamps(start, np.arange(len(self.names)))
        self.positions = np.clip(start, self.lower, self.upper)
        self.goal = self.positions.copy()
        self.velocities = np.zeros(len(self.names))
        self._max_speed = 0.0
        self.max_speed = max_speed
        self.speed_limits = np.full(len(self.names), math.inf)
        if speed_limits is not None:
            limits = np.asarray(speed_limits, dtype=float)
            if limits.shape != (len(self.names),) or np.isnan(limits).any() or \
                    not np.all(limits > 0.0):
                raise ValueError(f"speed_limits: expected {len(self.names)} values > 0 "
                                 f"(inf: none), got {speed_limits!r}")
            self.speed_limits = limits

    def joint_speeds(self) -> np.ndarray:
        """Each joint's top speed now: its own limit, capped by ``max_speed`` when set."""
        if self._max_speed == 0.0:
            return self.speed_limits
        return np.minimum(self.speed_limits, self._max_speed)

    @property
    def instant(self) -> bool:
        """Whether goals are reached at once (no finite speed limit at all)."""
        return not np.isfinite(self.joint_speeds()).any()

    @property
    def max_speed(self) -> float:
        return self._max_speed

    @max_speed.setter
    def max_speed(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"max_speed must be a finite number >= 0, got {value!r}")
        self._max_speed = float(value)

    @staticmethod
    def _checked(values: Sequence[float], names: Sequence[str], what: str) -> np.ndarray:
        try:
            q = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{what} must be numbers, got {values!r}") from exc
        if q.shape != (len(names),):
            raise ValueError(f"{what}: expected {len(names)} values ({', '.join(names)}), "
                             f"got {q.size}")
        bad = [f"{n} = {v}" for n, v in zip(names, q.tolist()) if not math.isfinite(v)]
        if bad:
            raise ValueError(f"{what} must be finite: {', '.join(bad)}")
        return q

    def _clamps(self, values: np.ndarray, index: np.ndarray) -> tuple[Clamped, ...]:
        lower, upper = self.lower[index], self.upper[index]
        out = []
        for i, v, lo, hi in zip(index.tolist(), values.tolist(), lower.tolist(), upper.tolist()):
            if v < lo or v > hi:
                unit = "m" if self.joints[i].type == "prismatic" else "rad"
                out.append(Clamped(self.names[i], v, lo if v < lo else hi, unit))
        return tuple(out)

    def command(self, values: Sequence[float]) -> tuple[Clamped, ...]:
        """Set the goal of the commanded joints, clamped to their limits; the clamps made.

        Raises ValueError (and changes nothing) for a wrong length or non-finite values.
        """
        q = self._checked(values, self.commanded, "command")
        clamps = self._clamps(q, self._index)
        self.goal[self._index] = np.clip(q, self.lower[self._index], self.upper[self._index])
        if self.instant:
            self.positions[:] = self.goal
            self.velocities[:] = 0.0
        return clamps

    def advance(self, dt: float) -> bool:
        """Move toward the goal for ``dt`` seconds; whether any joint moved."""
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be a finite number >= 0, got {dt!r}")
        delta = self.goal - self.positions
        largest = float(np.abs(delta).max())
        if largest == 0.0:
            self.velocities[:] = 0.0
            return False
        if self.instant:
            self.positions[:] = self.goal
            self.velocities[:] = 0.0
            return True
        if dt == 0.0:
            return False
        fraction = min(1.0, straight_line_fraction(delta, self.joint_speeds() * dt))
        step = delta if fraction >= 1.0 else delta * fraction
        self.positions += step
        if fraction >= 1.0:
            self.positions[:] = self.goal  # exactly, without rounding residue
        self.velocities[:] = step / dt
        return True

    @property
    def at_goal(self) -> bool:
        return bool(np.array_equal(self.positions, self.goal))


def straight_line_fraction(delta: np.ndarray, reach: np.ndarray) -> float:
    """The largest fraction of ``delta`` (per joint) that moves no joint farther than its
    ``reach`` (inf: unbounded); >= 1 when the whole of it does. Joints that do not move do
    not count."""
    moving = delta != 0.0
    if not moving.any():
        return math.inf
    with np.errstate(over="ignore"):  # a tiny delta: an inf ratio, i.e. unbounded
        ratios = reach[moving] / np.abs(delta[moving])
    return float(ratios.min())


def urdf_speed_limits(joints: Sequence[UrdfJoint], cap: float = 0.0) -> np.ndarray:
    """The URDF velocity limits of ``joints`` (inf where none), each capped by ``cap`` when
    it is > 0."""
    limits = np.array([j.velocity for j in joints], dtype=float)
    return np.minimum(limits, cap) if cap > 0.0 else limits


def positions_by_name(names: Sequence[str], positions: Sequence[float],
                      wanted: Sequence[str]) -> np.ndarray:
    """The positions of ``wanted`` joints from a joint-state message's name/position lists.

    Raises :class:`InputError` (a ValueError) naming the problem: mismatched lengths, a wanted
    joint missing or repeated, or a non-finite value of a wanted joint (others are not looked
    at).
    """
    if len(names) != len(positions):
        raise InputError("position", "length", f"joint state has {len(names)} names but "
                         f"{len(positions)} positions")
    index: dict[str, int] = {}
    repeated = set()
    for i, name in enumerate(names):
        if name in index:
            repeated.add(name)
        index[name] = i
    missing = [name for name in wanted if name not in index]
    if missing:
        raise InputError("name", "missing", f"joint state lacks {', '.join(missing)}")
    twice = [name for name in wanted if name in repeated]
    if twice:
        raise InputError("name", "repeated", f"joint state repeats {', '.join(twice)}")
    q = np.array([float(positions[index[name]]) for name in wanted])
    bad = [f"{n} = {v}" for n, v in zip(wanted, q.tolist()) if not math.isfinite(v)]
    if bad:
        raise InputError("position", "finite",
                         f"joint state values must be finite: {', '.join(bad)}")
    return q

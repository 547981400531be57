"""URDF of an ARMAR-III style upper body (fixed torso, two 7-DoF arms), generated from DH rows.

Kept as a script so that ``urdf/armar3.urdf`` can be regenerated and checked byte-for-byte:

    python -m reach_rl_ros.robot.armar3_urdf urdf/armar3.urdf    # write the file
    python -m reach_rl_ros.robot.armar3_urdf                      # print to stdout

Kinematics follow KIT's Simox model ArmarIII-RightArm (standard DH: joint i contributes
RotZ(q_i + offset_i)·TransZ(d_i)·TransX(a_i)·RotX(alpha_i), after the arm base
RotZ(−90°)·RotX(90°) at the shoulder point, and the TCP is TransZ(130 mm) after row 7).

``base_link`` follows ROS REP 103: x forward, y left, z up, so the right arm is on −y. The
Simox numbers keep their own frame, ``simox_base`` (x right, y forward, z up), a fixed child of
``base_link`` turned by RotZ(−90°) about their common origin: a point (x, y, z) in
``simox_base`` is (y, −x, z) in ``base_link``. Below it nothing is converted: ``simox_base``
is the platform, ``arms_center`` is 1.375 m above it and 0.123 m forward, each shoulder point
0.232 m to its side. The torso has no joints.

The left arm is the exact mirror image of the right one through the sagittal plane (Simox
x = 0, REP 103 y = 0): with M = diag(−1, 1, 1) in ``simox_base`` every fixed transform (R, p)
becomes (M R M, M p) while all joint axes stay (0, 0, 1), so q_left = −q_right gives mirrored
postures and the left limits are the negated, swapped right ones. Simox's own left arm uses a
different DH table (offset 75°, d −7.5 mm); it is deliberately not copied, so that left/right
symmetry holds exactly.

Masses, inertias (solid cylinders along the segments), effort and velocity limits are plausible
placeholders, not data from the robot; the visuals are simple primitives.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np


class DHRow(NamedTuple):
    """One standard-DH row of the right arm, in Simox's units (mm, degrees)."""

    simox_name: str
    offset_deg: float
    d_mm: float
    a_mm: float
    alpha_deg: float
    lower_deg: float
    upper_deg: float


DH_ROWS_RIGHT: tuple[DHRow, ...] = (
    DHRow("Shoulder 1", 90.0, 0.0, 0.0, 90.0, -106.94, 80.0),
    DHRow("Shoulder 2", 105.0, 0.0, 0.0, 90.0, -13.85, 94.62),
    DHRow("Upperarm", -90.0, -310.0, 20.0, 90.0, -108.11, 73.94),
    DHRow("Elbow", 90.0, 7.5, 0.0, -90.0, -114.58, 55.0),
    DHRow("Underarm", 90.0, -240.0, 0.0, -90.0, -69.65, 108.25),
    DHRow("Wrist 1", -90.0, 0.0, 0.0, -90.0, -29.18, 29.88),
    DHRow("Wrist 2", -90.0, 0.0, 0.0, 90.0, -30.9, 50.87),
)
"""Right arm rows, q = 0 at Simox's zero posture (upper arm down, forearm forward)."""

ARM_BASE_ROTATION_DEG = (-90.0, 90.0)
"""Simox "Right Arm Base": RotZ(−90°)·RotX(90°), applied at the shoulder point before row 1."""

TCP_OFFSET_MM = 130.0
"""TCP = TransZ(130 mm) after row 7."""

ARMS_CENTER_XYZ = (0.0, 0.123, 1.375)
"""Simox "Center of Arms" in ``simox_base`` (m, identity rotation)."""

SHOULDER_XYZ = {"right": (0.232, 0.0, 0.0), "left": (-0.232, 0.0, 0.0)}
"""Shoulder points in ``arms_center`` (m, identity rotation)."""

BASE_FRAME = "base_link"
"""The root: REP 103 axes (x forward, y left, z up); targets and hand poses are given in it."""
SIMOX_FRAME = "simox_base"
"""The frame of the Simox numbers (x right, y forward, z up), at ``base_link``'s origin."""
SIMOX_YAW_DEG = -90.0
"""``base_link`` → ``simox_base`` is RotZ(−90°): Simox's x (right) is REP 103's −y."""
SIDES = ("right", "left")

_STEMS = ("shoulder_1", "shoulder_2", "upperarm", "elbow", "underarm", "wrist_1", "wrist_2")

JOINT_NAMES: dict[str, list[str]] = {s: [f"{s}_{stem}_joint" for stem in _STEMS] for s in SIDES}
LINK_NAMES: dict[str, list[str]] = {s: [f"{s}_{stem}_link" for stem in _STEMS] for s in SIDES}
FRAME_NAMES: dict[str, dict[str, str]] = {
    s: {
        "shoulder": f"{s}_shoulder",
        "elbow": f"{s}_elbow",
        "wrist": f"{s}_wrist_center",
        "tcp": f"{s}_tcp",
    }
    for s in SIDES
}

# Placeholders, not from the robot: (effort N·m, velocity rad/s) per joint.
_EFFORT_VELOCITY = ((60.0, 1.5), (60.0, 1.5), (40.0, 1.5), (40.0, 1.5), (20.0, 2.0),
                    (20.0, 2.0), (20.0, 2.0))

# Placeholders for the moving links: (mass kg, cylinder radius m, hub length m). A hub length
# means a short cylinder about the joint axis (links without a segment); None means a cylinder
# from the link origin to the next joint (or the TCP), centre of mass at its middle.
_LINK_BODIES: tuple[tuple[float, float, float | None], ...] = (
    (0.9, 0.05, 0.10),
    (0.7, 0.05, 0.10),
    (2.5, 0.045, None),
    (0.5, 0.04, 0.09),
    (1.5, 0.04, None),
    (0.2, 0.03, 0.05),
    (0.8, 0.035, None),
)

_TORSO_MASS = 15.0
_TORSO_BOX = (0.30, 0.22, 0.55)  # m, hanging below the arms centre
_MIRROR = np.diag([-1.0, 1.0, 1.0])
_DIGITS = 12  # enough that rpy round-off stays far below 1e-9 rad
_ALL_DIGITS = 17  # a double to the last bit


# --- homogeneous transforms -------------------------------------------------------------------


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _transform(R: np.ndarray | None = None, p: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


def arm_base_transform() -> np.ndarray:
    """The fixed right-arm base (shoulder point → joint 1 frame), as a 4x4 matrix."""
    yaw, roll = (math.radians(a) for a in ARM_BASE_ROTATION_DEG)
    return _transform(_rot_z(yaw) @ _rot_x(roll))


def dh_fixed_transform(row: DHRow) -> np.ndarray:
    """The joint-independent part RotZ(offset)·TransZ(d)·TransX(a)·RotX(alpha) of a row, in m."""
    return (
        _transform(_rot_z(math.radians(row.offset_deg)))
        @ _transform(p=(0.0, 0.0, row.d_mm / 1000.0))
        @ _transform(p=(row.a_mm / 1000.0, 0.0, 0.0))
        @ _transform(_rot_x(math.radians(row.alpha_deg)))
    )


def _mirrored(T: np.ndarray) -> np.ndarray:
    """(M R M, M p): the same transform seen through the sagittal mirror."""
    out = np.eye(4)
    out[:3, :3] = _MIRROR @ T[:3, :3] @ _MIRROR
    out[:3, 3] = _MIRROR @ T[:3, 3]
    return out


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF (roll, pitch, yaw) with R = Rz(yaw)·Ry(pitch)·Rx(roll), exact also at pitch = ±90°.

    Yaw is read from the first column unless cos(pitch) vanishes (then only roll ∓ yaw is
    defined and yaw is set to 0). Roll and pitch are then read from Rz(yaw)ᵀ·R, which is
    Ry(pitch)·Rx(roll) up to round-off, so the rebuilt matrix stays accurate even when the
    first column is nearly zero and the yaw estimate is poor.
    """
    R = np.asarray(R, dtype=float)
    yaw = 0.0 if math.hypot(R[0, 0], R[1, 0]) < 1e-12 else math.atan2(R[1, 0], R[0, 0])
    A = _rot_z(yaw).T @ R
    roll = math.atan2(-A[1, 2], A[1, 1])
    pitch = math.atan2(-A[2, 0], A[0, 0])
    return roll, pitch, yaw


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Inverse of :func:`matrix_to_rpy` (URDF convention)."""
    roll, pitch, yaw = rpy
    return _rot_z(yaw) @ _rot_y(pitch) @ _rot_x(roll)


def _axis_alignment(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +z onto ±direction (a cylinder does not care about the sign)."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    if d[2] < 0.0:
        d = -d
    axis = np.cross([0.0, 0.0, 1.0], d)
    s, c = np.linalg.norm(axis), d[2]
    if s < 1e-15:
        return np.eye(3)
    k = axis / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


# --- model description --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Visual:
    origin: np.ndarray  # 4x4 in the link frame
    geometry: str  # URDF geometry element; primitives are symmetric, so mirroring keeps it
    material: str


@dataclass(frozen=True)
class _Inertial:
    mass: float
    com: np.ndarray  # in the link frame
    inertia: np.ndarray  # 3x3 about the centre of mass, link axes


@dataclass(frozen=True)
class _Link:
    name: str
    inertial: _Inertial | None = None
    visuals: tuple[_Visual, ...] = ()


@dataclass(frozen=True)
class _Joint:
    name: str
    parent: str
    child: str
    origin: np.ndarray
    limit: tuple[float, float, float, float] | None = None  # lower, upper, effort, velocity
    exact: bool = False
    """Write the origin to the last bit (the REP 103 turn): Pinocchio's matrix then is a signed
    permutation up to 2e-16, where 12 digits would turn every point by another 5e-12 rad."""


def _cylinder_inertia(mass: float, radius: float, length: float, R: np.ndarray) -> np.ndarray:
    """Solid cylinder about its centre, its axis along R·z."""
    across = mass * (3.0 * radius**2 + length**2) / 12.0
    along = mass * radius**2 / 2.0
    return R @ np.diag([across, across, along]) @ R.T


def _segment_body(
    mass: float, radius: float, start: np.ndarray, end: np.ndarray, material: str
) -> tuple[_Inertial, _Visual]:
    """Cylinder from ``start`` to ``end`` (link frame), used for both inertia and visual."""
    R = _axis_alignment(end - start)
    length = float(np.linalg.norm(end - start))
    middle = (start + end) / 2.0
    inertial = _Inertial(mass, middle, _cylinder_inertia(mass, radius, length, R))
    geometry = f'<cylinder radius="{_fmt(radius)}" length="{_fmt(length)}"/>'
    return inertial, _Visual(_transform(R, middle), geometry, material)


def _sphere(radius: float, material: str) -> tuple[_Visual, ...]:
    return (_Visual(np.eye(4), f'<sphere radius="{_fmt(radius)}"/>', material),)


def _right_arm() -> list[tuple[_Joint, _Link]]:
    """The right arm as (joint, child link) pairs, parents before children."""
    zero = np.zeros(3)
    fixed = [dh_fixed_transform(row) for row in DH_ROWS_RIGHT]
    names, links, frames = JOINT_NAMES["right"], LINK_NAMES["right"], FRAME_NAMES["right"]
    tcp = fixed[6] @ _transform(p=(0.0, 0.0, TCP_OFFSET_MM / 1000.0))
    out = [
        (_Joint("right_shoulder_joint", "arms_center", frames["shoulder"],
                _transform(p=SHOULDER_XYZ["right"])),
         _Link(frames["shoulder"], visuals=_sphere(0.07, "armar_grey"))),
        (_Joint("right_arm_base_joint", frames["shoulder"], "right_arm_base",
                arm_base_transform()),
         _Link("right_arm_base")),
    ]
    parent, origin = "right_arm_base", np.eye(4)
    for i, row in enumerate(DH_ROWS_RIGHT):
        mass, radius, hub = _LINK_BODIES[i]
        if hub is None:
            end = (tcp if i == 6 else fixed[i])[:3, 3]
            inertial, visual = _segment_body(mass, radius, zero, end, "armar_blue")
            link = _Link(links[i], inertial, (visual,))
        else:
            inertial = _Inertial(mass, zero, _cylinder_inertia(mass, radius, hub, np.eye(3)))
            link = _Link(links[i], inertial)
        effort, velocity = _EFFORT_VELOCITY[i]
        limit = (math.radians(row.lower_deg), math.radians(row.upper_deg), effort, velocity)
        out.append((_Joint(names[i], parent, links[i], origin, limit), link))
        parent, origin = links[i], fixed[i]
    for frame, link_index, T, radius in (
        ("elbow", 2, fixed[2], 0.055),
        ("wrist", 4, fixed[4], 0.045),
        ("tcp", 6, tcp, 0.015),
    ):
        name = frames[frame]
        material = "armar_red" if frame == "tcp" else "armar_grey"
        joint = _Joint(f"{name}_frame_joint", links[link_index], name, T)
        out.append((joint, _Link(name, visuals=_sphere(radius, material))))
    return out


def _left_arm() -> list[tuple[_Joint, _Link]]:
    """Mirror image of the right arm: (M R M, M p) everywhere, limits negated and swapped."""

    def name(text: str) -> str:
        return text.replace("right_", "left_", 1)

    out = []
    for joint, link in _right_arm():
        limit = joint.limit
        if limit is not None:
            limit = (-limit[1], -limit[0], limit[2], limit[3])
        mirrored_joint = replace(
            joint, name=name(joint.name), parent=name(joint.parent), child=name(joint.child),
            origin=_mirrored(joint.origin), limit=limit,
        )
        inertial = link.inertial
        if inertial is not None:
            inertial = _Inertial(inertial.mass, _MIRROR @ inertial.com,
                                 _MIRROR @ inertial.inertia @ _MIRROR)
        visuals = tuple(replace(v, origin=_mirrored(v.origin)) for v in link.visuals)
        out.append((mirrored_joint, _Link(name(link.name), inertial, visuals)))
    return out


def _torso() -> list[tuple[_Joint, _Link]]:
    """Fixed ``simox_base`` → ``arms_center``; the torso mass sits on the child (a root link
    with inertia draws a KDL warning in robot_state_publisher)."""
    box = np.array(_TORSO_BOX)
    centre = np.array([0.0, 0.0, 0.05 - box[2] / 2.0])
    a, b, c = box
    inertia = _TORSO_MASS / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    size = " ".join(_fmt(x) for x in box)
    torso = _Link(
        "arms_center",
        _Inertial(_TORSO_MASS, centre, inertia),
        (_Visual(_transform(p=centre), f'<box size="{size}"/>', "armar_grey"),),
    )
    return [(_Joint("arms_center_joint", SIMOX_FRAME, "arms_center",
                    _transform(p=ARMS_CENTER_XYZ)), torso)]


def simox_base_transform() -> np.ndarray:
    """``base_link`` → ``simox_base`` as a 4x4 matrix: the only turn between REP 103 and Simox."""
    return _transform(_rot_z(math.radians(SIMOX_YAW_DEG)))


def _simox_base() -> list[tuple[_Joint, _Link]]:
    """Fixed ``base_link`` → ``simox_base``, which carries the platform: a wheel base disc and a
    column up to the torso."""
    column_top = ARMS_CENTER_XYZ[2] + 0.05 - _TORSO_BOX[2]
    column_height = column_top - 0.3
    platform = _Link(
        SIMOX_FRAME,
        visuals=(
            _Visual(_transform(p=(0.0, 0.0, 0.15)), '<cylinder radius="0.35" length="0.3"/>',
                    "armar_grey"),
            _Visual(_transform(p=(0.0, ARMS_CENTER_XYZ[1], 0.3 + column_height / 2.0)),
                    f'<box size="0.2 0.2 {_fmt(column_height)}"/>', "armar_grey"),
        ),
    )
    return [(_Joint("simox_base_joint", BASE_FRAME, SIMOX_FRAME, simox_base_transform(),
                    exact=True), platform)]


# --- XML -------------------------------------------------------------------------------------


def _fmt(x: float, digits: int = _DIGITS) -> str:
    """Fixed, platform-independent float text; round-off dust and −0 become 0."""
    x = float(x)
    if abs(x) < 1e-12:
        x = 0.0
    return f"{x:.{digits}g}"


def _vec(values: Sequence[float], digits: int = _DIGITS) -> str:
    return " ".join(_fmt(v, digits) for v in values)


def _origin(T: np.ndarray, digits: int = _DIGITS) -> str:
    rpy = matrix_to_rpy(T[:3, :3])
    return f'<origin xyz="{_vec(T[:3, 3], digits)}" rpy="{_vec(rpy, digits)}"/>'


_INERTIA_KEYS = (("ixx", (0, 0)), ("ixy", (0, 1)), ("ixz", (0, 2)), ("iyy", (1, 1)),
                 ("iyz", (1, 2)), ("izz", (2, 2)))


def _link_xml(link: _Link) -> list[str]:
    if link.inertial is None and not link.visuals:
        return [f'  <link name="{link.name}"/>']
    lines = [f'  <link name="{link.name}">']
    if link.inertial is not None:
        inertia = link.inertial.inertia
        lines += [
            "    <inertial>",
            f'      <origin xyz="{_vec(link.inertial.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_fmt(link.inertial.mass)}"/>',
            '      <inertia '
            + " ".join(f'{key}="{_fmt(inertia[i, j])}"' for key, (i, j) in _INERTIA_KEYS)
            + "/>",
            "    </inertial>",
        ]
    for visual in link.visuals:
        lines += [
            "    <visual>",
            f"      {_origin(visual.origin)}",
            f"      <geometry>{visual.geometry}</geometry>",
            f'      <material name="{visual.material}"/>',
            "    </visual>",
        ]
    lines.append("  </link>")
    return lines


def _joint_xml(joint: _Joint) -> list[str]:
    kind = "fixed" if joint.limit is None else "revolute"
    lines = [
        f'  <joint name="{joint.name}" type="{kind}">',
        f'    <parent link="{joint.parent}"/>',
        f'    <child link="{joint.child}"/>',
        f"    {_origin(joint.origin, _ALL_DIGITS if joint.exact else _DIGITS)}",
    ]
    if joint.limit is not None:
        lower, upper, effort, velocity = joint.limit
        lines += [
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_fmt(lower)}" upper="{_fmt(upper)}" effort="{_fmt(effort)}"'
            f' velocity="{_fmt(velocity)}"/>',
        ]
    lines.append("  </joint>")
    return lines


_MATERIALS = (("armar_grey", "0.7 0.7 0.7 1"), ("armar_blue", "0.2 0.3 0.6 1"),
              ("armar_red", "0.8 0.1 0.1 1"))


def build_urdf() -> str:
    """The complete URDF text; deterministic, so the committed copy can be diffed."""
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by reach_rl_ros/robot/armar3_urdf.py; do not edit. Regenerate with",
        "     python -m reach_rl_ros.robot.armar3_urdf urdf/armar3.urdf",
        "     base_link: REP 103 (x forward, y left, z up). simox_base: base_link turned by",
        "     -90 deg about z, Simox's frame (x right, y forward, z up), which the numbers are in.",
        "     Kinematics: Simox ArmarIII-RightArm DH rows; left arm = mirror (Simox x -> -x).",
        "     Masses, inertias, effort and velocity limits are placeholders, not robot data."
        " -->",
        '<robot name="armar3_upper_body">',
    ]
    for name, rgba in _MATERIALS:
        lines.append(f'  <material name="{name}"><color rgba="{rgba}"/></material>')
    lines += _link_xml(_Link(BASE_FRAME))
    for joint, link in [*_simox_base(), *_torso(), *_right_arm(), *_left_arm()]:
        lines += _joint_xml(joint)
        lines += _link_xml(link)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Write the URDF to the given path, or print it when no path is given."""
    parser = argparse.ArgumentParser(
        prog="python -m reach_rl_ros.robot.armar3_urdf", description=__doc__.splitlines()[0]
    )
    parser.add_argument("output", nargs="?", type=Path, help="URDF file to write (default: stdout)")
    args = parser.parse_args(argv)
    text = build_urdf()
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

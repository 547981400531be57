"""robot.armar3_urdf: the committed URDF, checked in Pinocchio against an independent DH
reference typed in again here (so a slip in the generator's table or transforms shows up)."""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.robot import armar3_urdf
from reach_rl_ros.robot.armar3_urdf import BASE_FRAME, FRAME_NAMES, JOINT_NAMES, build_urdf

ROOT = Path(__file__).resolve().parents[1]
URDF_PATH = ROOT / "urdf" / "armar3.urdf"
REGENERATE = "regenerate with `python -m reach_rl_ros.robot.armar3_urdf urdf/armar3.urdf`"

# Simox ArmarIII-RightArm, re-typed: offset (deg), d (mm), a (mm), alpha (deg), limits (deg).
ROWS = np.array([
    [90.0, 0.0, 0.0, 90.0, -106.94, 80.0],
    [105.0, 0.0, 0.0, 90.0, -13.85, 94.62],
    [-90.0, -310.0, 20.0, 90.0, -108.11, 73.94],
    [90.0, 7.5, 0.0, -90.0, -114.58, 55.0],
    [90.0, -240.0, 0.0, -90.0, -69.65, 108.25],
    [-90.0, 0.0, 0.0, -90.0, -29.18, 29.88],
    [-90.0, 0.0, 0.0, 90.0, -30.9, 50.87],
])
LOWER_RIGHT = np.radians(ROWS[:, 4])
UPPER_RIGHT = np.radians(ROWS[:, 5])
ARMS_CENTER = np.array([0.0, 0.123, 1.375])  # Simox: x right, y forward, z up
RIGHT_SHOULDER = np.array([0.232, 0.0, 0.0])
TCP_MM = 130.0
SIMOX_IN_BASE = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""Simox axes in base_link (REP 103: x forward, y left, z up): (x, y, z) ↦ (y, −x, z)."""
M = np.diag([1.0, -1.0, 1.0])  # the sagittal mirror in base_link (y = 0)
LINK_M = np.diag([-1.0, 1.0, 1.0])  # the same mirror in the links' own (Simox-derived) axes
POSTURES = 400


def rx(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def ry(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def reference_right(q: np.ndarray) -> dict[str, np.ndarray]:
    """Right-arm points (m, in base_link) and the TCP rotation, straight from the DH table."""
    T = np.eye(4)
    T[:3, :3] = SIMOX_IN_BASE
    T = T @ trans(*ARMS_CENTER) @ trans(*RIGHT_SHOULDER)
    out = {"shoulder": T[:3, 3].copy()}
    T = T @ rz(np.radians(-90.0)) @ rx(np.radians(90.0))
    for i, (offset, d, a, alpha, _, _) in enumerate(ROWS):
        T = T @ rz(q[i] + np.radians(offset)) @ trans(z=d / 1000) @ trans(x=a / 1000)
        T = T @ rx(np.radians(alpha))
        if i == 2:
            out["elbow"] = T[:3, 3].copy()
        elif i == 4:
            out["wrist"] = T[:3, 3].copy()
    T = T @ trans(z=TCP_MM / 1000)
    out["tcp"] = T[:3, 3].copy()
    out["tcp_rotation"] = T[:3, :3].copy()
    return out


def rebuild_rpy(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF convention R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    roll, pitch, yaw = rpy
    return (rz(yaw) @ ry(pitch) @ rx(roll))[:3, :3]


# --- the file ---------------------------------------------------------------------------------


def test_committed_urdf_is_up_to_date():
    assert URDF_PATH.read_text(encoding="utf-8") == build_urdf(), REGENERATE


def test_build_is_deterministic_and_well_formed():
    text = build_urdf()
    assert build_urdf() == text
    robot = ET.fromstring(text)
    links = [link.get("name") for link in robot.iter("link")]
    joints = robot.findall("joint")
    assert len(links) == len(set(links))
    assert len({j.get("name") for j in joints}) == len(joints)
    assert len(links) == len(joints) + 1  # a tree
    revolute = [j for j in joints if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == JOINT_NAMES["right"] + JOINT_NAMES["left"]
    for joint in revolute:
        assert joint.find("axis").get("xyz") == "0 0 1"
    for side in FRAME_NAMES.values():
        assert set(side.values()) <= set(links)
    assert BASE_FRAME in links
    assert "-0 " not in text and 'e-1' not in text  # no negative zeros or round-off dust


def test_module_prints_the_same_text():
    out = subprocess.run([sys.executable, "-m", "reach_rl_ros.robot.armar3_urdf"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == build_urdf()


def test_main_writes_the_file(tmp_path):
    target = tmp_path / "sub" / "armar3.urdf"
    assert armar3_urdf.main([str(target)]) == 0
    assert target.read_text(encoding="utf-8") == build_urdf()


def test_generator_needs_numpy_only():
    script = (
        "import sys\n"
        "sys.modules['pinocchio'] = None\n"
        "from reach_rl_ros.robot.armar3_urdf import build_urdf\n"
        "assert build_urdf().startswith('<?xml')\n"
    )
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_constants_match_the_retyped_table():
    table = np.array([row[1:] for row in armar3_urdf.DH_ROWS_RIGHT], dtype=float)
    np.testing.assert_array_equal(table, ROWS)


# --- rpy --------------------------------------------------------------------------------------


def assert_rpy_round_trip(R: np.ndarray) -> None:
    rpy = armar3_urdf.matrix_to_rpy(R)
    assert -np.pi / 2 - 1e-12 <= rpy[1] <= np.pi / 2 + 1e-12
    np.testing.assert_allclose(rebuild_rpy(rpy), R, atol=1e-12)
    np.testing.assert_allclose(armar3_urdf.rpy_to_matrix(rpy), R, atol=1e-12)


@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1))
def test_rpy_round_trip_on_random_rotations(quaternion):
    w, x, y, z = np.asarray(quaternion) / np.linalg.norm(quaternion)
    R = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
    assert_rpy_round_trip(R)


def test_rpy_round_trip_on_all_axis_aligned_rotations():
    count = 0
    for perm in ([0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]):
        for signs in np.ndindex(2, 2, 2):
            R = np.zeros((3, 3))
            R[[0, 1, 2], perm] = [1 - 2 * s for s in signs]
            if np.linalg.det(R) > 0:
                assert_rpy_round_trip(R)
                count += 1
    assert count == 24


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2])
@pytest.mark.parametrize("gap", [0.0, 1e-15, 1e-13, 1e-11, 1e-9, 1e-6])
def test_rpy_round_trip_at_and_near_gimbal_lock(pitch, gap):
    rng = np.random.default_rng(7)
    for roll, yaw in rng.uniform(-np.pi, np.pi, size=(50, 2)):
        p = pitch - np.sign(pitch) * gap
        assert_rpy_round_trip(rebuild_rpy((roll, p, yaw)))


# --- Pinocchio --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model():
    pin = pytest.importorskip("pinocchio")
    return pin.buildModelFromXML(URDF_PATH.read_text(encoding="utf-8"))


def q_indices(model, side: str) -> list[int]:
    return [model.joints[model.getJointId(name)].idx_q for name in JOINT_NAMES[side]]


def limits(side: str) -> tuple[np.ndarray, np.ndarray]:
    if side == "right":
        return LOWER_RIGHT, UPPER_RIGHT
    return -UPPER_RIGHT, -LOWER_RIGHT


def pinocchio_points(model, data, q: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    import pinocchio as pin

    pin.framesForwardKinematics(model, data, q)
    out = {}
    for side, frames in FRAME_NAMES.items():
        poses = {key: data.oMf[model.getFrameId(name)] for key, name in frames.items()}
        out[side] = {key: pose.translation.copy() for key, pose in poses.items()}
        out[side]["tcp_rotation"] = poses["tcp"].rotation.copy()
    return out


def full_q(model, q_right: np.ndarray, q_left: np.ndarray) -> np.ndarray:
    q = np.zeros(model.nq)
    q[q_indices(model, "right")] = q_right
    q[q_indices(model, "left")] = q_left
    return q


def random_postures(rng: np.random.Generator, side: str, count: int) -> np.ndarray:
    lower, upper = limits(side)
    return rng.uniform(lower, upper, size=(count, 7))


def test_joints_are_fourteen_revolute_z(model):
    assert model.nq == model.nv == 14
    assert sorted(model.names[1:]) == sorted(JOINT_NAMES["right"] + JOINT_NAMES["left"])
    for i in range(1, model.njoints):
        assert model.joints[i].shortname() == "JointModelRZ", model.names[i]


def test_frames_exist(model):
    names = {frame.name for frame in model.frames}
    assert BASE_FRAME in names
    for frames in FRAME_NAMES.values():
        assert set(frames.values()) <= names


@pytest.mark.parametrize("side", ["right", "left"])
def test_limits_match_the_table(model, side):
    lower, upper = limits(side)
    idx = q_indices(model, side)
    np.testing.assert_allclose(model.lowerPositionLimit[idx], lower, rtol=0, atol=1e-10)
    np.testing.assert_allclose(model.upperPositionLimit[idx], upper, rtol=0, atol=1e-10)
    assert np.all(model.effortLimit[idx] > 0) and np.all(model.velocityLimit[idx] > 0)


def test_forward_kinematics_match_the_dh_reference(model):
    data = model.createData()
    rng = np.random.default_rng(2024)
    q_right = random_postures(rng, "right", POSTURES)
    q_left = random_postures(rng, "left", POSTURES)
    for qr, ql in zip(q_right, q_left):
        got = pinocchio_points(model, data, full_q(model, qr, ql))
        right, left = reference_right(qr), reference_right(-ql)
        for key in ("shoulder", "elbow", "wrist", "tcp"):
            np.testing.assert_allclose(got["right"][key], right[key], rtol=0, atol=1e-6)
            np.testing.assert_allclose(got["left"][key], M @ left[key], rtol=0, atol=1e-6)
        np.testing.assert_allclose(got["right"]["tcp_rotation"], right["tcp_rotation"],
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(got["left"]["tcp_rotation"],
                                   M @ left["tcp_rotation"] @ LINK_M, rtol=0, atol=1e-9)


def test_left_arm_mirrors_the_right_arm(model):
    """Pinocchio against itself: left at q is the mirror of right at −q."""
    data = model.createData()
    rng = np.random.default_rng(5)
    for qr in random_postures(rng, "right", 100):
        got = pinocchio_points(model, data, full_q(model, qr, -qr))
        for key in ("shoulder", "elbow", "wrist", "tcp"):
            np.testing.assert_allclose(got["left"][key], M @ got["right"][key], atol=1e-12)


def test_zero_posture(model):
    """Upper arm hangs ~15° abducted, forearm horizontal and forward (values in mm, REP 103:
    x forward, y left, so outward is −y for the right arm)."""
    got = pinocchio_points(model, model.createData(), np.zeros(model.nq))
    expected = {
        "elbow": [20.0, -80.2, -299.4],
        "wrist": [260.0, -87.5, -297.5],
        "tcp": [390.0, -87.5, -297.5],
    }
    for side, mirror in (("right", np.eye(3)), ("left", M)):
        shoulder = got[side]["shoulder"]
        np.testing.assert_allclose(shoulder, mirror @ [0.123, -0.232, 1.375], atol=1e-12)
        for key, xyz in expected.items():
            offset_mm = (got[side][key] - shoulder) * 1000
            np.testing.assert_allclose(offset_mm, mirror @ xyz, atol=0.05, err_msg=f"{side} {key}")


def test_base_link_is_rep103(model):
    """REP 103: x forward, y left, z up. At the zero posture both hands are in front of the
    robot, the right one on −y and the left one on +y, at the height of the hanging elbow."""
    got = pinocchio_points(model, model.createData(), np.zeros(model.nq))
    right, left = got["right"]["tcp"], got["left"]["tcp"]
    np.testing.assert_allclose(right, [0.513, -0.3195, 1.0775], atol=5e-5)
    np.testing.assert_allclose(left, [0.513, 0.3195, 1.0775], atol=5e-5)


def test_simox_base_is_base_link_turned_by_minus_90_deg(model):
    """The Simox numbers sit in simox_base: a point (x, y, z) there is (y, −x, z) in base_link,
    up to the 2e-16 of Pinocchio's quaternion (the URDF writes the angle to the last bit)."""
    import pinocchio as pin

    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    pose = data.oMf[model.getFrameId(armar3_urdf.SIMOX_FRAME)]
    np.testing.assert_allclose(pose.rotation, SIMOX_IN_BASE, rtol=0, atol=3e-16)
    assert not pose.translation.any()
    np.testing.assert_allclose(armar3_urdf.simox_base_transform()[:3, :3], SIMOX_IN_BASE,
                               rtol=0, atol=1e-16)


@pytest.mark.parametrize("side", ["right", "left"])
def test_segment_lengths_are_constant(model, side):
    data = model.createData()
    rng = np.random.default_rng(11)
    upper_arm, forearm = math.hypot(0.310, 0.020), math.hypot(0.240, 0.0075)
    for qs in random_postures(rng, side, 200):
        q = full_q(model, qs, np.zeros(7)) if side == "right" else full_q(model, np.zeros(7), qs)
        p = pinocchio_points(model, data, q)[side]
        assert np.linalg.norm(p["elbow"] - p["shoulder"]) == pytest.approx(upper_arm, abs=1e-9)
        assert np.linalg.norm(p["wrist"] - p["elbow"]) == pytest.approx(forearm, abs=1e-9)
        assert np.linalg.norm(p["tcp"] - p["wrist"]) == pytest.approx(TCP_MM / 1000, abs=1e-9)


@pytest.mark.parametrize("side", ["right", "left"])
def test_wrist_centre_ignores_underarm_and_wrist_joints(model, side):
    data = model.createData()
    rng = np.random.default_rng(13)
    lower, upper = limits(side)
    for qs in random_postures(rng, side, 50):
        moved = qs.copy()
        moved[4:] = rng.uniform(lower[4:], upper[4:])
        points = []
        for posture in (qs, moved):
            pair = (posture, np.zeros(7)) if side == "right" else (np.zeros(7), posture)
            points.append(pinocchio_points(model, data, full_q(model, *pair))[side])
        np.testing.assert_allclose(points[0]["wrist"], points[1]["wrist"], atol=1e-12)
        np.testing.assert_allclose(points[0]["elbow"], points[1]["elbow"], atol=1e-12)


def test_inertias_are_physical(model):
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        assert inertia.mass > 0, model.names[i]
        eig = np.linalg.eigvalsh(inertia.inertia)  # about the centre of mass, ascending
        assert eig[0] > 0, model.names[i]
        assert eig[0] + eig[1] >= eig[2] - 1e-12, model.names[i]


def test_arms_have_the_same_masses(model):
    for right, left in zip(JOINT_NAMES["right"], JOINT_NAMES["left"]):
        r, lft = model.inertias[model.getJointId(right)], model.inertias[model.getJointId(left)]
        assert r.mass == pytest.approx(lft.mass)
        np.testing.assert_allclose(lft.lever, LINK_M @ r.lever, atol=1e-12)
        np.testing.assert_allclose(lft.inertia, LINK_M @ r.inertia @ LINK_M, atol=1e-12)


def test_visuals_load(model):
    import pinocchio as pin

    text = URDF_PATH.read_text(encoding="utf-8")
    geometry = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    # Platform disc and column, torso box, and per arm: 3 joint spheres, 3 segment cylinders and
    # a TCP marker.
    assert geometry.ngeoms == 3 + 2 * 7

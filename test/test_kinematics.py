"""reach_rl_ros.robot.kinematics: FK against independent computations, IK round trips, limits,
unreachable requests and input checking, on both ARMAR-III arms and both arms of
example-robot-data's ``human`` model.

Every ArmKinematics is built once per session (its IK seed tables cost ~0.3 s); the random
draws are seeded, so a failure reproduces.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from reach_rl_ros.config import ArmKinematicsConfig, ConfigError  # noqa: E402
from reach_rl_ros.robot import armar3_urdf  # noqa: E402
from reach_rl_ros.robot.kinematics import (  # noqa: E402
    SOLVED,
    ArmKinematics,
    IKResult,
    UnreachableError,
    _solve_spd4,
)

ROOT = Path(__file__).resolve().parents[1]
ARMAR_URDF = ROOT / "urdf" / "armar3.urdf"
ROUND_TRIPS = 300
"""Random postures per arm for the IK round trip (the brief asks for at least 300)."""
WIDE_DRAWS = 60
"""Parameter sets per arm drawn over the whole angle ranges (most are unreachable)."""
HUMAN_PARTS = ("shoulder_Z", "shoulder_X", "shoulder_Y", "elbow_Z", "elbow_Y", "wrist_Z",
               "wrist_X")


def human_urdf() -> Path:
    erd = pytest.importorskip("example_robot_data")
    relative = "human_description/robots/human.urdf"
    return Path(erd.getModelPath(relative)) / relative


def human_config(side: str, held_joints_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
                 ) -> ArmKinematicsConfig:
    """One arm of the human model; ISB frame (x forward, y up, z right)."""
    return ArmKinematicsConfig(
        joints=tuple(f"{side}_{part}" for part in HUMAN_PARTS), base_frame="universe",
        shoulder_frame=f"{side}_shoulder_Z", elbow_frame=f"{side}_elbow_Z",
        wrist_frame=f"{side}_wrist_Z", tcp_frame=f"{side}_hand",
        lateral_axis=(0.0, 0.0, 1.0 if side == "right" else -1.0), forward_axis=(1.0, 0.0, 0.0),
        up_axis=(0.0, 1.0, 0.0), held_joints_deg=held_joints_deg)


# Left arms hold non-zero forearm/wrist values, so "held joints stay held" means something.
ARMS = {
    "armar_right": (lambda: ARMAR_URDF, lambda: ArmKinematicsConfig.armar3("right")),
    "armar_left": (lambda: ARMAR_URDF,
                   lambda: ArmKinematicsConfig.armar3("left", held_joints_deg=(10.0, -5.0, 20.0))),
    "human_right": (human_urdf, lambda: human_config("right")),
    "human_left": (human_urdf, lambda: human_config("left", (15.0, 30.0, -10.0))),
}
SEGMENT_LENGTHS = {
    "armar_right": (math.hypot(0.310, 0.020), math.hypot(0.240, 0.0075)),
    "armar_left": (math.hypot(0.310, 0.020), math.hypot(0.240, 0.0075)),
    "human_right": (0.276, 0.287),
    "human_left": (0.276, 0.287),
}


@functools.cache
def make_arm(name: str) -> ArmKinematics:
    urdf, config = ARMS[name]
    return ArmKinematics(urdf(), config())


@pytest.fixture(scope="module", params=list(ARMS))
def arm_name(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture(scope="module")
def arm(arm_name: str) -> ArmKinematics:
    return make_arm(arm_name)


def rng_for(name: str, salt: int) -> np.random.Generator:
    return np.random.default_rng([sum(name.encode()), salt])


def random_postures(arm: ArmKinematics, rng: np.random.Generator, count: int) -> np.ndarray:
    """Postures uniform inside the limits of the solved joints, held joints at their values."""
    q = rng.uniform(arm.lower, arm.upper, size=(count, len(arm.joint_names)))
    q[:, SOLVED:] = arm.held
    return q


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors, robust for nearly parallel ones (atan2 of cross and dot)."""
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(np.dot(a, b))))


def segment_error_deg(arm: ArmKinematics, joints: np.ndarray, params: np.ndarray) -> float:
    """The larger angle between requested and achieved upper-arm / forearm directions, with the
    achieved ones taken from the frame points (so yaw ambiguity at a vertical segment is moot)."""
    state = arm.forward(joints)
    elbow, wrist = arm.targets(params)
    return max(angle_deg(state.elbow - state.shoulder, elbow - arm.shoulder),
               angle_deg(state.wrist - state.elbow, wrist - elbow))


def point_error_m(arm: ArmKinematics, joints: np.ndarray, params: np.ndarray) -> float:
    state = arm.forward(joints)
    elbow, wrist = arm.targets(params)
    return max(float(np.linalg.norm(state.elbow - elbow)),
               float(np.linalg.norm(state.wrist - wrist)))


# -- an independent forward kinematics -----------------------------------------------------------


@functools.cache
def full_model(name: str) -> tuple[pin.Model, pin.Data]:
    """The whole URDF model, loaded afresh (no reduced model, no ArmKinematics code)."""
    model = pin.buildModelFromUrdf(str(ARMS[name][0]()))
    return model, model.createData()


def reference_points(name: str, joints: np.ndarray) -> dict[str, np.ndarray]:
    """Shoulder, elbow, wrist and TCP positions in the base frame from the full model."""
    model, data = full_model(name)
    cfg = ARMS[name][1]()
    q = pin.neutral(model)
    for joint, value in zip(cfg.joints, joints):
        q[model.joints[model.getJointId(joint)].idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    base = data.oMf[model.getFrameId(cfg.base_frame)]
    frames = {"shoulder": cfg.shoulder_frame, "elbow": cfg.elbow_frame,
              "wrist": cfg.wrist_frame, "tcp": cfg.tcp_frame}
    return {key: base.actInv(data.oMf[model.getFrameId(frame)]).translation.copy()
            for key, frame in frames.items()}


def reference_parameters(cfg: ArmKinematicsConfig, shoulder: np.ndarray, elbow: np.ndarray,
                         wrist: np.ndarray) -> np.ndarray:
    """The four angles as defined in words: θ from the downward vertical, β from the upward
    one, yaws from forward toward lateral (written here without sf_params)."""
    lateral, forward, up = (np.array(a) for a in (cfg.lateral_axis, cfg.forward_axis,
                                                    cfg.up_axis))
    u, f = elbow - shoulder, wrist - elbow
    theta = math.radians(angle_deg(u, -up))
    beta = math.radians(angle_deg(f, up))
    eta = math.atan2(float(u @ lateral), float(u @ forward))
    alpha = math.atan2(float(f @ lateral), float(f @ forward))
    return np.array([theta, eta, beta, alpha])


def assert_parameters_close(got: np.ndarray, want: np.ndarray, atol: float = 1e-9) -> None:
    """Elevations directly, yaws modulo 2π and only where the segment is not vertical."""
    np.testing.assert_allclose(got[[0, 2]], want[[0, 2]], atol=atol)
    for k, elevation in ((1, want[0]), (3, want[2])):
        if math.sin(elevation) > 1e-6:
            gap = (got[k] - want[k] + math.pi) % (2 * math.pi) - math.pi
            assert abs(gap) < atol / math.sin(elevation), (k, got, want)


def dh_right(q: np.ndarray) -> dict[str, np.ndarray]:
    """ARMAR-III right arm points (base_link) with plain numpy from the DH table."""

    def rot(axis: int, angle: float) -> np.ndarray:
        c, s = math.cos(angle), math.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        T = np.eye(4)
        T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
        return T

    def shift(x: float = 0.0, z: float = 0.0) -> np.ndarray:
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    shoulder = np.eye(4)  # in simox_base (x right, y forward, z up) ...
    shoulder[:3, 3] = np.add(armar3_urdf.ARMS_CENTER_XYZ, armar3_urdf.SHOULDER_XYZ["right"])
    T = rot(2, math.radians(armar3_urdf.SIMOX_YAW_DEG)) @ shoulder  # ... turned into REP 103
    out = {"shoulder": T[:3, 3].copy()}
    yaw, roll = (math.radians(a) for a in armar3_urdf.ARM_BASE_ROTATION_DEG)
    T = T @ rot(2, yaw) @ rot(0, roll)
    for i, row in enumerate(armar3_urdf.DH_ROWS_RIGHT):
        T = (T @ rot(2, q[i] + math.radians(row.offset_deg)) @ shift(z=row.d_mm / 1000)
             @ shift(x=row.a_mm / 1000) @ rot(0, math.radians(row.alpha_deg)))
        if i == 2:
            out["elbow"] = T[:3, 3].copy()
        elif i == 4:
            out["wrist"] = T[:3, 3].copy()
    out["tcp"] = (T @ shift(z=armar3_urdf.TCP_OFFSET_MM / 1000))[:3, 3]
    return out


# -- forward kinematics --------------------------------------------------------------------------


def test_forward_matches_the_full_model(arm_name: str, arm: ArmKinematics) -> None:
    rng = rng_for(arm_name, 1)
    postures = rng.uniform(arm.lower, arm.upper, size=(60, 7))  # all seven joints move
    for q in [np.zeros(7), arm.middle, *postures]:
        state = arm.forward(q)
        ref = reference_points(arm_name, q)
        for key, got in (("shoulder", state.shoulder), ("elbow", state.elbow),
                         ("wrist", state.wrist), ("tcp", state.tcp_position)):
            np.testing.assert_allclose(got, ref[key], rtol=0, atol=1e-12, err_msg=key)
        want = reference_parameters(arm.config, ref["shoulder"], ref["elbow"], ref["wrist"])
        assert_parameters_close(state.parameters, want)
        np.testing.assert_array_equal(arm.parameters(q), state.parameters)
        R = state.tcp_rotation
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_forward_on_armar_matches_the_dh_table() -> None:
    arm = make_arm("armar_right")
    rng = np.random.default_rng(3)
    for q in [np.zeros(7), *rng.uniform(arm.lower, arm.upper, size=(40, 7))]:
        state, ref = arm.forward(q), dh_right(q)
        for key, got in (("shoulder", state.shoulder), ("elbow", state.elbow),
                         ("wrist", state.wrist), ("tcp", state.tcp_position)):
            # the URDF stores rpy with 12 digits: a few 1e-12 m of round-off
            np.testing.assert_allclose(got, ref[key], rtol=0, atol=1e-10, err_msg=key)


@pytest.mark.parametrize("side", ["right", "left"])
def test_armar_zero_posture_parameters(side: str) -> None:
    """Upper arm ~15° out and down, forearm horizontal, almost straight forward."""
    ref = dh_right(np.zeros(7))  # the left arm at −q mirrors the right one at q
    want = reference_parameters(ArmKinematicsConfig.armar3("right"), ref["shoulder"],
                                ref["elbow"], ref["wrist"])
    np.testing.assert_allclose(np.degrees(want), [15.4, 76.0, 89.5, 1.7], atol=0.05)
    got = make_arm(f"armar_{side}").parameters(np.zeros(7))
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_mirror_symmetry_of_the_parameters() -> None:
    """ARMAR's left arm at −q mirrors the right at q; the human model's left joint axes are
    mirrored already, so there q itself gives the mirror posture."""
    rng = np.random.default_rng(4)
    armar_r, armar_l = make_arm("armar_right"), make_arm("armar_left")
    human_r, human_l = make_arm("human_right"), make_arm("human_left")
    for q in rng.uniform(armar_r.lower, armar_r.upper, size=(30, 7)):
        np.testing.assert_allclose(armar_l.parameters(-q), armar_r.parameters(q), atol=1e-12)
    for q in rng.uniform(human_r.lower, human_r.upper, size=(30, 7)):
        np.testing.assert_allclose(human_l.parameters(q), human_r.parameters(q), atol=1e-12)


def test_segment_lengths(arm_name: str, arm: ArmKinematics) -> None:
    upper_arm, forearm = SEGMENT_LENGTHS[arm_name]
    assert arm.upper_arm_length == pytest.approx(upper_arm, abs=1e-9)
    assert arm.forearm_length == pytest.approx(forearm, abs=1e-9)
    for q in rng_for(arm_name, 2).uniform(arm.lower, arm.upper, size=(30, 7)):
        state = arm.forward(q)
        assert np.linalg.norm(state.elbow - state.shoulder) == pytest.approx(upper_arm, abs=1e-9)
        assert np.linalg.norm(state.wrist - state.elbow) == pytest.approx(forearm, abs=1e-9)
        np.testing.assert_array_equal(state.shoulder, arm.shoulder)


def test_forward_results_do_not_change_with_later_calls(arm_name: str, arm: ArmKinematics
                                                        ) -> None:
    """Pinocchio hands out views into its data: an ArmState must own its arrays."""
    first, second = random_postures(arm, rng_for(arm_name, 9), 2)
    state = arm.forward(first)
    kept = {name: np.array(getattr(state, name)) for name in
            ("parameters", "shoulder", "elbow", "wrist", "tcp_position", "tcp_rotation")}
    arm.forward(second)
    arm.solve(arm.forward(second).parameters)
    for name, value in kept.items():
        np.testing.assert_array_equal(getattr(state, name), value, err_msg=name)


def test_parameters_fast_path_equals_forward(arm_name: str, arm: ArmKinematics) -> None:
    for q in random_postures(arm, rng_for(arm_name, 10), 50):
        np.testing.assert_array_equal(arm.parameters(q), arm.forward(q).parameters)


def test_forward_unwraps_yaws_toward_a_reference() -> None:
    arm = make_arm("armar_right")
    q = arm.middle
    plain = arm.parameters(q)
    turned = arm.forward(q, reference=plain + np.array([0.0, 2 * math.pi, 0.0, -2 * math.pi]))
    np.testing.assert_allclose(turned.parameters - plain, [0, 2 * math.pi, 0, -2 * math.pi],
                               atol=1e-12)


def test_to_shoulder_frame(arm: ArmKinematics) -> None:
    cfg = arm.config
    point = (arm.shoulder + 0.1 * np.array(cfg.lateral_axis) + 0.2 * np.array(cfg.forward_axis)
             + 0.3 * np.array(cfg.up_axis))
    np.testing.assert_allclose(arm.to_shoulder_frame(point), [0.1, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(arm.to_shoulder_frame(np.stack([point, arm.shoulder])),
                               [[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]], atol=1e-15)


# -- inverse kinematics: round trips -------------------------------------------------------------


def check_round_trip(arm: ArmKinematics, q_true: np.ndarray, result: IKResult,
                     label: str) -> list[str]:
    """Problems with one solution (empty when it is fine)."""
    params = arm.parameters(q_true)
    problems = []
    if not result.reachable:
        problems.append(f"{label}: not reachable: {result.explain()}")
    if np.any(result.joints < arm.lower) or np.any(result.joints > arm.upper):
        problems.append(f"{label}: joints outside the limits: {np.degrees(result.joints)}")
    if not np.array_equal(result.joints[SOLVED:], arm.held):
        problems.append(f"{label}: held joints moved: {np.degrees(result.joints[SOLVED:])}")
    error = segment_error_deg(arm, result.joints, params)
    if error > 0.1:
        problems.append(f"{label}: directions {error:.3g}° off for q={np.degrees(q_true)}")
    return problems


def test_round_trip_from_the_default_seed(arm_name: str, arm: ArmKinematics) -> None:
    problems = []
    for i, q in enumerate(random_postures(arm, rng_for(arm_name, 3), ROUND_TRIPS)):
        problems += check_round_trip(arm, q, arm.solve(arm.parameters(q)), f"cold #{i}")
    assert not problems, "\n".join(problems[:10])


def test_round_trip_from_a_warm_seed(arm_name: str, arm: ArmKinematics) -> None:
    """A seed a few degrees from the true posture (a learner's previous step): converges
    without the structured seeds, in a few iterations."""
    rng = rng_for(arm_name, 4)
    problems, iterations = [], []
    for i, q in enumerate(random_postures(arm, rng, ROUND_TRIPS)):
        seed = arm.clamp(q + rng.normal(0.0, math.radians(3.0), size=7))
        result = arm.solve(arm.parameters(q), seed)
        iterations.append(result.iterations)
        problems += check_round_trip(arm, q, result, f"warm #{i}")
    assert not problems, "\n".join(problems[:10])
    assert np.median(iterations) <= 8, np.median(iterations)


def test_round_trip_at_singular_postures(arm_name: str, arm: ArmKinematics) -> None:
    """A vertical upper arm or forearm (undefined yaw) and a straight elbow, where reachable."""
    targets = [np.array([0.0, 0.0, 90.0, 0.0]), np.array([0.0, 0.0, 180.0, 0.0]),
               np.array([90.0, 0.0, 0.0, 0.0]), np.array([90.0, 0.0, 90.0, 0.0])]
    for deg in targets:
        params = np.radians(deg)
        result = arm.solve(params)
        error = point_error_m(arm, result.joints, params)
        assert result.reachable == (error <= arm.config.reach_tolerance_m), (deg, error)
        if result.reachable:
            assert segment_error_deg(arm, result.joints, params) < 0.1, deg


def test_solve_with_the_true_posture_as_seed_returns_at_once() -> None:
    arm = make_arm("armar_right")
    q = arm.clamp(np.radians([-20.0, 40.0, 10.0, -60.0, 0.0, 0.0, 0.0]))
    result = arm.solve(arm.parameters(q), q)
    assert result.reachable and result.iterations == 1
    np.testing.assert_array_equal(result.joints, q)


# -- limits and unreachable requests -------------------------------------------------------------


def test_wide_requests_stay_inside_the_limits(arm_name: str, arm: ArmKinematics) -> None:
    rng = rng_for(arm_name, 5)
    low, high = [0.0, -math.pi, 0.0, -math.pi], [math.pi, math.pi, math.pi, math.pi]
    reachable = 0
    for params in rng.uniform(low, high, size=(WIDE_DRAWS, 4)):
        seed = None if rng.random() < 0.5 else random_postures(arm, rng, 1)[0]
        result = arm.solve(params, seed)
        assert np.all(result.joints >= arm.lower) and np.all(result.joints <= arm.upper)
        np.testing.assert_array_equal(result.joints[SOLVED:], arm.held)
        if result.reachable:
            reachable += 1
            assert result.position_error_m <= arm.config.reach_tolerance_m
            assert segment_error_deg(arm, result.joints, params) < 0.1
            assert result.explain() == "reachable"
        else:
            assert result.position_error_m > arm.config.reach_tolerance_m
            text = result.explain()
            assert "unreachable" in text and "mm" in text
            assert set(result.limited_joints) <= set(arm.joint_names[:SOLVED])
            for name in result.limited_joints:
                assert name in text
    assert 0 < reachable < WIDE_DRAWS  # the draw covers both outcomes


def test_reported_errors_describe_the_returned_joints(arm_name: str, arm: ArmKinematics) -> None:
    """position_error_m, direction_error_deg and reachable are those of result.joints, also
    when the solver runs out of iterations."""
    rng = rng_for(arm_name, 6)
    low, high = [0.0, -math.pi, 0.0, -math.pi], [math.pi, math.pi, math.pi, math.pi]
    for params in rng.uniform(low, high, size=(WIDE_DRAWS // 2, 4)):
        result = arm.solve(params)
        error = point_error_m(arm, result.joints, params)
        assert result.position_error_m == pytest.approx(error, rel=1e-9, abs=1e-12)
        assert result.direction_error_deg == pytest.approx(
            segment_error_deg(arm, result.joints, params), rel=1e-6, abs=1e-5)  # acos near 0
        assert result.reachable == (error <= arm.config.reach_tolerance_m)


def test_folded_elbow_is_unreachable(arm: ArmKinematics) -> None:
    """Upper arm down, forearm straight up: 180° of elbow flexion, beyond every arm's range."""
    params = np.zeros(4)
    result = arm.solve(params)
    assert not result.reachable
    assert result.position_error_m > 0.05
    with pytest.raises(UnreachableError, match="unreachable") as caught:
        arm.joints_for(params)
    assert isinstance(caught.value, ValueError)
    assert arm.joint_names[3] in str(caught.value)  # the elbow sits on its limit


def test_forearm_pointing_back_into_the_body_is_unreachable(arm: ArmKinematics) -> None:
    """Upper arm horizontal forward, forearm horizontal backward."""
    with pytest.raises(UnreachableError, match="unreachable within the joint limits"):
        arm.joints_for(np.radians([90.0, 0.0, 90.0, 180.0]))


def test_armar_cannot_raise_the_upper_arm_overhead() -> None:
    """θ = 170° is beyond ARMAR-III's shoulder; the human model's shoulder reaches it."""
    params = np.radians([170.0, 0.0, 90.0, 0.0])
    with pytest.raises(UnreachableError, match="unreachable") as caught:
        make_arm("armar_right").joints_for(params)
    assert "right_shoulder_1_joint" in str(caught.value)
    human = make_arm("human_right")
    joints = human.joints_for(params)
    assert segment_error_deg(human, joints, params) < 0.1


# -- input checking --------------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # inf·0 in a
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])               # frame change
def test_non_finite_inputs_are_rejected(bad: float) -> None:
    arm = make_arm("armar_right")
    q = np.zeros(7)
    q[2] = bad
    params = np.radians([30.0, 20.0, 80.0, 10.0])
    p_bad = params.copy()
    p_bad[1] = bad
    with pytest.raises(ValueError, match="joint values must be finite"):
        arm.forward(q)
    with pytest.raises(ValueError, match="joint values must be finite"):
        arm.parameters(q)
    with pytest.raises(ValueError, match="arm parameters must be finite"):
        arm.solve(p_bad)
    with pytest.raises(ValueError, match="joint values must be finite"):
        arm.solve(params, seed=q)
    with pytest.raises(ValueError, match="arm parameters must be finite"):
        arm.targets(p_bad)
    with pytest.raises(ValueError, match="arm parameters must be finite"):
        arm.joints_for(p_bad)
    with pytest.raises(ValueError, match="finite"):
        arm.natural_posture(arm.shoulder + np.array([0.0, bad, 0.0]))


@pytest.mark.parametrize("length", [0, 1, 4, 6, 8])
def test_wrong_length_inputs_are_rejected(length: int) -> None:
    arm = make_arm("armar_right")
    values = np.full(length, 0.1)
    if length != 7:
        with pytest.raises(ValueError, match="expected 7 joint values"):
            arm.forward(values)
        with pytest.raises(ValueError, match="expected 7 joint values"):
            arm.solve(np.radians([30.0, 20.0, 80.0, 10.0]), seed=values)
    if length != 4:
        with pytest.raises(ValueError, match="expected the four arm parameters"):
            arm.solve(values)
        with pytest.raises(ValueError, match="expected the four arm parameters"):
            arm.targets(values)
    if length != 3:
        with pytest.raises(ValueError, match="3 coordinates"):
            arm.natural_posture(values)


def test_wrongly_shaped_inputs_are_rejected() -> None:
    arm = make_arm("armar_right")
    with pytest.raises(ValueError, match="expected 7 joint values"):
        arm.forward(np.zeros((2, 7)))
    with pytest.raises(ValueError, match="expected the four arm parameters"):
        arm.solve(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="3 coordinates"):
        arm.natural_posture(0.5)
    with pytest.raises(ValueError, match="scale must be a positive number"):
        arm.natural_posture(arm.shoulder, scale=0.0)


def test_unknown_joint_is_rejected() -> None:
    cfg = ArmKinematicsConfig.armar3("right")
    joints = ("no_such_joint", *cfg.joints[1:])
    with pytest.raises(ValueError, match="joints not in the model: no_such_joint"):
        ArmKinematics(ARMAR_URDF, ArmKinematicsConfig(joints=joints))


@pytest.mark.parametrize("key", ["base_frame", "shoulder_frame", "elbow_frame", "wrist_frame",
                                 "tcp_frame"])
def test_unknown_frame_is_rejected(key: str) -> None:
    cfg = ArmKinematicsConfig(**{key: "no_such_frame"})
    with pytest.raises(ValueError, match=rf"frame 'no_such_frame' \({key}\) is not in the model"):
        ArmKinematics(ARMAR_URDF, cfg)


def test_held_values_outside_the_limits_are_rejected() -> None:
    cfg = ArmKinematicsConfig.armar3("right", held_joints_deg=(0.0, 45.0, 0.0))  # ±30° joint
    with pytest.raises(ValueError, match=r"held joint values outside the limits: "
                                         r"right_wrist_1_joint = 45\.00°"):
        ArmKinematics(ARMAR_URDF, cfg)


def test_missing_urdf_file_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="URDF file not found"):
        ArmKinematics(tmp_path / "nothing.urdf")
    with pytest.raises(ValueError, match="URDF file not found"):
        ArmKinematics(str(tmp_path))  # a directory is not a file


@pytest.mark.parametrize("text", [
    "<robot",
    "<robot name='x'><link name='a'/>",
    "<not_a_robot/>",
    "<robot name='empty'></robot>",
    armar3_urdf.build_urdf()[:6000],
])
def test_malformed_urdf_text_is_rejected(text: str) -> None:
    with pytest.raises(ValueError, match="could not parse the URDF text"):
        ArmKinematics(text)


def test_malformed_urdf_file_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "broken.urdf"
    path.write_text(armar3_urdf.build_urdf()[:6000], encoding="utf-8")
    with pytest.raises(ValueError, match="could not load the URDF"):
        ArmKinematics(path)


def test_urdf_without_the_arm_is_rejected() -> None:
    text = "<robot name='x'><link name='a'/></robot>"
    with pytest.raises(ValueError, match="joints not in the model"):
        ArmKinematics(text)


@pytest.mark.parametrize(("changes", "match"), [
    ({"up_axis": (0.0, 1.0, 0.0)}, "orthogonal"),
    ({"forward_axis": (0.6, 0.8, 0.0)}, "orthogonal"),
    ({"lateral_axis": (2.0, 0.0, 0.0)}, "unit vector"),
    ({"lateral_axis": (1.0, 0.0)}, "3 values"),
    ({"joints": armar3_urdf.JOINT_NAMES["right"][:6]}, "7 names"),
    ({"joints": (*armar3_urdf.JOINT_NAMES["right"][:6], "right_shoulder_1_joint")},
     "must not repeat"),
    ({"tcp_frame": ""}, "tcp_frame"),
    ({"held_joints_deg": (0.0, math.nan, 0.0)}, "held_joints_deg"),
])
def test_invalid_config_raises_config_error(changes: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ArmKinematicsConfig(**changes)


def test_urdf_path_and_text_give_identical_results() -> None:
    by_path = make_arm("armar_right")
    by_text = ArmKinematics(armar3_urdf.build_urdf(), ArmKinematicsConfig.armar3("right"))
    by_str = ArmKinematics(str(ARMAR_URDF), ArmKinematicsConfig.armar3("right"))
    rng = np.random.default_rng(8)
    np.testing.assert_array_equal(by_text.lower, by_path.lower)
    np.testing.assert_array_equal(by_text.upper, by_path.upper)
    for q in random_postures(by_path, rng, 20):
        a, b, c = by_path.forward(q), by_text.forward(q), by_str.forward(q)
        for field in ("parameters", "elbow", "wrist", "tcp_position", "tcp_rotation"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
            np.testing.assert_array_equal(getattr(a, field), getattr(c, field))
        params = a.parameters + rng.normal(0.0, 0.05, size=4)
        ra, rb = by_path.solve(params), by_text.solve(params)
        np.testing.assert_array_equal(ra.joints, rb.joints)
        assert (ra.reachable, ra.iterations, ra.position_error_m) == (
            rb.reachable, rb.iterations, rb.position_error_m)


# -- the 4×4 solver --------------------------------------------------------------------------------


@pytest.mark.parametrize("rank", [0, 1, 2, 3, 4])
def test_solve_spd4_equals_numpy(rank: int) -> None:
    """Positive semi-definite A (rank-deficient too, like JᵀJ at a singularity) plus damping."""
    rng = np.random.default_rng(rank)
    for _ in range(200):
        B = rng.normal(size=(4, rank)) * 10.0 ** rng.uniform(-3, 1)
        A = B @ B.T
        damping = float(np.linalg.norm(A) + 1.0) * 10.0 ** rng.uniform(-8, 0)
        b = rng.normal(size=4)
        want = np.linalg.solve(A + damping * np.eye(4), b)
        got = np.array(_solve_spd4(A.tolist(), b.tolist(), damping))
        assert np.linalg.norm(got - want) <= 1e-6 * np.linalg.norm(want), (A, damping)


def test_solve_spd4_with_a_pinned_row() -> None:
    """The active-set form the IK uses: a row/column replaced by the identity, zero rhs."""
    rng = np.random.default_rng(9)
    B = rng.normal(size=(4, 4))
    A = B @ B.T
    A[1, :], A[:, 1] = 0.0, 0.0
    A[1, 1] = 1.0
    b = rng.normal(size=4)
    b[1] = 0.0
    got = _solve_spd4(A.tolist(), b.tolist(), 1e-8)
    np.testing.assert_allclose(got, np.linalg.solve(A + 1e-8 * np.eye(4), b), rtol=1e-9)
    assert got[1] == 0.0


# -- natural posture -------------------------------------------------------------------------------


def test_natural_posture_straight_ahead(arm: ArmKinematics) -> None:
    """50 cm straight ahead of the shoulder is Soechting & Flanders' published example; the
    posture is then either solved or reported unreachable, consistently."""
    target = arm.shoulder + 0.5 * np.array(arm.config.forward_axis)
    np.testing.assert_allclose(arm.to_shoulder_frame(target), [0.0, 0.5, 0.0], atol=1e-15)
    params = arm.natural_posture(target)
    np.testing.assert_allclose(np.degrees(params), [51.0, 13.2, 66.4, -10.0], atol=1e-9)
    result = arm.solve(params)
    if result.reachable:
        assert segment_error_deg(arm, result.joints, params) < 0.1
        np.testing.assert_array_equal(arm.joints_for(params), result.joints)
    else:
        assert result.position_error_m > arm.config.reach_tolerance_m
        with pytest.raises(UnreachableError, match="unreachable"):
            arm.joints_for(params)
    assert np.all(result.joints >= arm.lower) and np.all(result.joints <= arm.upper)


def test_natural_posture_scaled_and_lateral(arm: ArmKinematics) -> None:
    """scale stretches the distance; a target out to the side has azimuth χ = 90°."""
    forward, lateral = np.array(arm.config.forward_axis), np.array(arm.config.lateral_axis)
    scaled = arm.natural_posture(arm.shoulder + 0.8 * forward, scale=1.6)
    np.testing.assert_allclose(np.degrees(scaled), [51.0, 13.2, 66.4, -10.0], atol=1e-9)
    side = np.degrees(arm.natural_posture(arm.shoulder + 0.4 * lateral))
    np.testing.assert_allclose(side, [40.0, 13.2 + 0.86 * 90, 61.0, -10.0 + 1.08 * 90],
                               atol=1e-9)

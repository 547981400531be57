"""reach_rl_ros.robot.sf_params: the four Soechting–Flanders angles ↔ segment directions, and the
natural-posture regression, checked against numbers worked out by hand (numpy only)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from reach_rl_ros.robot.sf_params import (
    AT_SHOULDER_M,
    PARAMETER_NAMES,
    directions,
    forearm_direction,
    natural_posture,
    parameters_from_directions,
    parameters_of_segments,
    points_at,
    segment_directions,
    unwrap_yaws,
    upper_arm_direction,
)

# Elevations kept off the vertical (sin > 0.05), where the yaw is undefined.
EDGE = math.asin(0.05)
elevation = st.floats(EDGE, math.pi - EDGE)
yaw = st.floats(-math.pi, math.pi)
any_angle = st.floats(-20.0, 20.0)
component = st.floats(-10.0, 10.0)


@st.composite
def parameters(draw: st.DrawFn) -> np.ndarray:
    """(theta, eta, beta, alpha) away from the vertical singularities."""
    return np.array([draw(elevation), draw(yaw), draw(elevation), draw(yaw)])


@st.composite
def vectors(draw: st.DrawFn) -> np.ndarray:
    """A 3-vector that is not (nearly) zero, so its direction is defined."""
    v = np.array([draw(component) for _ in range(3)])
    if np.linalg.norm(v) < 1e-3:
        v = v + np.array([0.0, 0.0, 1.0])
    return v


def wrapped(a: np.ndarray) -> np.ndarray:
    """Angles (radians) brought into [−π, π): compares yaws modulo whole turns."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_parameter_names() -> None:
    assert PARAMETER_NAMES == ("upper_arm_elevation", "upper_arm_yaw", "forearm_elevation",
                               "forearm_yaw")


def test_conventions_on_axis_postures() -> None:
    """θ from the downward vertical, β from the upward one, yaws from forward toward lateral
    (frame: x lateral, y forward, z up)."""
    deg = np.radians
    np.testing.assert_allclose(upper_arm_direction(0.0, 0.0), [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(upper_arm_direction(deg(90), 0.0), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(upper_arm_direction(deg(90), deg(90)), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(forearm_direction(0.0, 0.0), [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(forearm_direction(deg(90), 0.0), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(forearm_direction(deg(90), deg(-90)), [-1, 0, 0], atol=1e-15)


@given(parameters())
def test_directions_are_unit_vectors(p: np.ndarray) -> None:
    upper, fore = directions(p)
    assert upper.shape == fore.shape == (3,)
    assert math.isclose(float(np.linalg.norm(upper)), 1.0, abs_tol=1e-12)
    assert math.isclose(float(np.linalg.norm(fore)), 1.0, abs_tol=1e-12)


@given(st.lists(st.tuples(any_angle, any_angle, any_angle, any_angle), min_size=1, max_size=5))
def test_directions_are_unit_vectors_for_any_angles_batched(rows: list) -> None:
    """Also outside the canonical ranges and for a batch (..., 4)."""
    upper, fore = directions(np.array(rows))
    np.testing.assert_allclose(np.linalg.norm(upper, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(fore, axis=-1), 1.0, atol=1e-12)


@given(parameters(), st.floats(0.01, 100.0), st.floats(0.01, 100.0))
def test_parameters_from_directions_inverts_directions(p: np.ndarray, lu: float,
                                                      lf: float) -> None:
    """Segment lengths do not matter (the inputs need not be unit vectors)."""
    upper, fore = directions(p)
    back = parameters_from_directions(lu * upper, lf * fore)
    np.testing.assert_allclose(back[[0, 2]], p[[0, 2]], atol=1e-9)
    np.testing.assert_allclose(wrapped(back[[1, 3]] - p[[1, 3]]), 0.0, atol=1e-9)
    assert 0.0 <= back[0] <= math.pi and 0.0 <= back[2] <= math.pi
    assert -math.pi <= back[1] <= math.pi and -math.pi <= back[3] <= math.pi


@given(vectors(), vectors())
def test_directions_invert_parameters_from_directions(u: np.ndarray, f: np.ndarray) -> None:
    """The other way round, for any non-zero vectors (vertical ones included). Elevations
    come from arccos, whose resolution next to ±1 is √ε ≈ 1.5e-8 rad: hence 5e-8."""
    upper, fore = directions(parameters_from_directions(u, f))
    np.testing.assert_allclose(upper, u / np.linalg.norm(u), rtol=0, atol=5e-8)
    np.testing.assert_allclose(fore, f / np.linalg.norm(f), rtol=0, atol=5e-8)


@given(vectors(), vectors())
# Found on numpy 1.26: normalising f first flushed its denormal x to zero and turned the yaw.
@example(u=np.array([0.0, 0.0, 1.0]), f=np.array([5e-324, 0.0, 2.0]))
def test_parameters_of_segments_equals_array_version(u: np.ndarray, f: np.ndarray) -> None:
    np.testing.assert_allclose(parameters_of_segments(u, f), parameters_from_directions(u, f),
                               rtol=0, atol=1e-12)


@given(st.tuples(any_angle, any_angle, any_angle, any_angle))
def test_segment_directions_equals_array_version(p: tuple) -> None:
    fast_upper, fast_fore = segment_directions(np.array(p))
    upper, fore = directions(np.array(p))
    np.testing.assert_allclose(fast_upper, upper, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fast_fore, fore, rtol=0, atol=1e-15)


def test_parameters_of_segments_accepts_lists() -> None:
    np.testing.assert_allclose(parameters_of_segments([0, 1, 0], [1, 0, 0]),
                               [math.pi / 2, 0.0, math.pi / 2, math.pi / 2], atol=1e-15)


@given(st.tuples(any_angle, any_angle, any_angle, any_angle),
       st.tuples(any_angle, any_angle, any_angle, any_angle))
def test_unwrap_yaws_keeps_directions_and_lands_within_pi(p: tuple, ref: tuple) -> None:
    p_arr, ref_arr = np.array(p), np.array(ref)
    out = unwrap_yaws(p_arr, ref_arr)
    np.testing.assert_array_equal(out[[0, 2]], p_arr[[0, 2]])  # elevations untouched
    for k in (1, 3):
        assert abs(out[k] - ref_arr[k]) <= math.pi + 1e-9
        turns = (out[k] - p_arr[k]) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-9  # shifted by whole turns only
    for a, b in zip(directions(out), directions(p_arr)):
        np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_array_equal(p_arr, np.array(p))  # the input is not modified


def test_unwrap_yaws_example_and_batch() -> None:
    deg = np.radians
    out = unwrap_yaws(deg([[30, 170, 60, -170], [30, 10, 60, 10]]),
                      deg([[0, -170, 0, 170], [0, 350, 0, -350]]))
    np.testing.assert_allclose(np.degrees(out), [[30, -190, 60, 190], [30, 370, 60, -350]],
                               atol=1e-9)


# -- natural posture -----------------------------------------------------------------------------


def test_natural_posture_published_example() -> None:
    """Soechting & Flanders' example: a target 50 cm straight ahead of the shoulder."""
    got = np.degrees(natural_posture(np.array([0.0, 0.5, 0.0])))
    np.testing.assert_allclose(got, [51.0, 13.2, 66.4, -10.0], atol=1e-9)


def test_natural_posture_up_and_lateral() -> None:
    """x = y = 0.3 m, z = 0.3·√2 m: R = 60 cm, azimuth χ = 45°, elevation ψ = 45°.

    θ = −4 + 1.10·60 + 0.90·45 = 102.5;  η = 13.2 + 0.86·45 + 0.11·45 = 56.85
    β = 39.4 + 0.54·60 − 1.06·45 = 24.1;  α = −10 + 1.08·45 − 0.35·45 = 22.85
    """
    got = np.degrees(natural_posture(np.array([0.3, 0.3, 0.3 * math.sqrt(2.0)])))
    np.testing.assert_allclose(got, [102.5, 56.85, 24.1, 22.85], atol=1e-9)


def test_natural_posture_medial_side() -> None:
    """x = −0.4 m (across the body): R = 40 cm, χ = −90°, ψ = 0.

    θ = −4 + 44 = 40;  η = 13.2 − 77.4 = −64.2;  β = 39.4 + 21.6 = 61;  α = −10 − 97.2 = −107.2
    """
    got = np.degrees(natural_posture(np.array([-0.4, 0.0, 0.0])))
    np.testing.assert_allclose(got, [40.0, -64.2, 61.0, -107.2], atol=1e-9)


def test_natural_posture_below_shoulder() -> None:
    """y = 0.3, z = −0.3 m: R = 30√2 cm, χ = 0, ψ = −45°."""
    r = 30.0 * math.sqrt(2.0)
    want = [-4.0 + 1.10 * r - 0.90 * 45, 13.2 - 0.11 * 45, 39.4 + 0.54 * r + 1.06 * 45,
            -10.0 + 0.35 * 45]
    got = np.degrees(natural_posture(np.array([0.0, 0.3, -0.3])))
    np.testing.assert_allclose(got, want, atol=1e-9)


@given(st.tuples(component, component, component), st.floats(0.1, 10.0))
@example((0.0, 0.0, 5e-324), 2.0)  # failed on CI: 5e-324 / 2 rounds to 0, the shoulder itself
def test_natural_posture_scale_divides_distance(t: tuple, scale: float) -> None:
    """Angles χ and ψ do not change with scale, so scaling the arm equals shrinking R.

    Precondition: both target and target / scale are at least AT_SHOULDER_M from the
    shoulder, where their direction (the same one) is defined. Outside it each call that
    gets a target within AT_SHOULDER_M refuses it (the shoulder has no direction), and the
    call that does not still answers.
    """
    target = np.array(t)
    if points_at(target) and points_at(target / scale):
        np.testing.assert_allclose(natural_posture(target, scale),
                                   natural_posture(target / scale), atol=1e-9)
        return
    for near, call in ((target, lambda: natural_posture(target, scale)),
                       (target / scale, lambda: natural_posture(target / scale))):
        if points_at(near):
            assert np.all(np.isfinite(call()))
        else:
            with pytest.raises(ValueError, match="from the shoulder"):
                call()


@pytest.mark.parametrize("target", [
    (0.0, 0.0, 0.0), (-0.0, -0.0, 0.0), (0.0, -0.0, -0.0), (0.0, 0.0, 5e-324),
    (1e-200, -1e-200, 0.0), (0.0, 0.99e-9, 0.0), (5e-10, 5e-10, -5e-10)])
def test_natural_posture_refuses_a_target_at_the_shoulder(target: tuple) -> None:
    """Within AT_SHOULDER_M (1e-9 m) of the shoulder there is no direction to point in
    (atan2(±0, ±0) gives 0 or ±π by the signs of the zeros): ValueError naming the distance,
    whatever the scale, alone or in a batch; points_at says so beforehand."""
    assert AT_SHOULDER_M == 1e-9
    t = np.array(target)
    assert points_at(t) is False
    # math.hypot: np.linalg.norm squares first, and 1e-200² underflows to zero
    distance = re.escape(f"{math.hypot(*target):.3g} m from the shoulder")
    for scale in (1.0, 2.0, 0.1):
        with pytest.raises(ValueError, match=f"target is {distance}"):
            natural_posture(t, scale)
    with pytest.raises(ValueError, match=f"target is {distance}"):
        natural_posture(np.stack([[0.0, 0.5, 0.0], t]))
    np.testing.assert_array_equal(points_at(np.stack([[0.0, 0.5, 0.0], t])), [True, False])


def test_natural_posture_just_off_the_shoulder_points_along_the_target() -> None:
    """From AT_SHOULDER_M on, the regression holds as published: R ≈ 0, and χ, ψ are the
    target's own, also when the scale would shrink it below AT_SHOULDER_M."""
    ahead, up = np.array([0.0, 1e-9, 0.0]), np.array([0.0, 0.0, 2e-9])
    assert points_at(ahead) and points_at(up)
    np.testing.assert_allclose(np.degrees(natural_posture(ahead)),
                               [-4.0, 13.2, 39.4, -10.0], atol=1e-6)
    want_up = [-4.0 + 0.90 * 90, 13.2 + 0.11 * 90, 39.4 - 1.06 * 90, -10.0 - 0.35 * 90]
    np.testing.assert_allclose(np.degrees(natural_posture(up, scale=4.0)), want_up, atol=1e-6)
    with pytest.raises(ValueError, match="from the shoulder"):
        natural_posture(up / 4.0)  # dividing first lands within AT_SHOULDER_M


def test_natural_posture_takes_one_scale_per_posture() -> None:
    """An array of scales broadcasts against the target's leading dimensions."""
    target = np.array([0.3, 0.3, 0.3 * math.sqrt(2.0)])
    scales = np.array([0.5, 1.0, 2.0])
    got = natural_posture(target, scales)
    assert got.shape == (3, 4)
    for row, scale in zip(got, scales):
        np.testing.assert_allclose(row, natural_posture(target, float(scale)), atol=1e-15)
    targets = np.stack([target, [0.0, 0.5, 0.0]])
    np.testing.assert_allclose(natural_posture(targets, np.array([1.0, 2.0])),
                               [natural_posture(targets[0]), natural_posture(targets[1], 2.0)],
                               atol=1e-15)
    with pytest.raises(ValueError, match="scale must be a positive number"):
        natural_posture(target, np.array([1.0, 0.0]))


def test_natural_posture_scale_example() -> None:
    """A robot arm twice a human's: 1 m ahead is the human's 50 cm example."""
    got = np.degrees(natural_posture(np.array([0.0, 1.0, 0.0]), scale=2.0))
    np.testing.assert_allclose(got, [51.0, 13.2, 66.4, -10.0], atol=1e-9)


def test_natural_posture_batch_equals_rows() -> None:
    targets = np.array([[0.0, 0.5, 0.0], [0.3, 0.3, 0.3 * math.sqrt(2.0)], [-0.4, 0.0, 0.0]])
    batch = natural_posture(targets)
    assert batch.shape == (3, 4)
    for row, target in zip(batch, targets):
        np.testing.assert_allclose(row, natural_posture(target), atol=1e-15)


@pytest.mark.parametrize("target", [[0.1, 0.2], [0.1, 0.2, 0.3, 0.4], 0.5, [[0.1, 0.2]]])
def test_natural_posture_rejects_wrong_shape(target: object) -> None:
    with pytest.raises(ValueError, match="3 coordinates"):
        natural_posture(np.array(target))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_natural_posture_rejects_non_finite_target(bad: float) -> None:
    with pytest.raises(ValueError, match="finite"):
        natural_posture(np.array([0.0, bad, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        natural_posture(np.array([[0.0, 0.5, 0.0], [bad, 0.0, 0.0]]))


@pytest.mark.parametrize("scale", [0.0, -1.0, math.nan, math.inf])
def test_natural_posture_rejects_bad_scale(scale: float) -> None:
    with pytest.raises(ValueError, match="scale must be a positive number"):
        natural_posture(np.array([0.0, 0.5, 0.0]), scale)

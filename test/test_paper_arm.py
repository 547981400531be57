"""reach_rl_ros.envs.paper_arm: forward kinematics, reach, and the two touch tests."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config import PaperArmConfig
from reach_rl_ros.envs import PaperArm
from reach_rl_ros.envs.paper_arm import segment_direction, segment_touches_sphere

U = 10000.0 / 360.0  # kernel units per degree


def posture(*degrees: float) -> np.ndarray:
    return np.array(degrees, dtype=float) * U


@pytest.mark.parametrize(
    ("angles", "hand"),
    [
        ((0, 0, 0, 0), (2.0, 0.0, 0.0)),
        ((0, 90, 0, 90), (0.0, 0.0, 2.0)),  # both elevations 90°: straight up
        ((0, 270, 0, 270), (0.0, 0.0, -2.0)),
        ((90, 0, 90, 0), (0.0, 2.0, 0.0)),
        ((180, 0, 180, 0), (-2.0, 0.0, 0.0)),
        ((0, 0, 180, 0), (0.0, 0.0, 0.0)),  # folded back onto the shoulder
        ((0, 0, 0, 90), (1.0, 0.0, 1.0)),  # upper arm forward, forearm up
        ((360, 360, 360, 360), (2.0, 0.0, 0.0)),
        ((0, 180, 0, 0), (0.0, 0.0, 0.0)),  # elevation 180° points backwards
        ((45, 0, 45, 0), (np.sqrt(2), np.sqrt(2), 0.0)),
    ],
)
def test_hand_of_known_postures(angles, hand):
    arm = PaperArm(PaperArmConfig())
    np.testing.assert_allclose(arm.hand(posture(*angles)[None])[0], hand, atol=1e-12)


def test_elbow_is_the_first_segment():
    arm = PaperArm(PaperArmConfig(segment_lengths=(1.5, 0.5)))
    s = posture(90, 0, 0, 90)[None]
    np.testing.assert_allclose(arm.elbow(s)[0], [0.0, 1.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(arm.hand(s)[0], [0.0, 1.5, 0.5], atol=1e-12)


def test_segment_direction_is_unit_and_matches_definition():
    rng = np.random.default_rng(0)
    az, el = rng.uniform(0, 2 * np.pi, 100), rng.uniform(0, 2 * np.pi, 100)
    u = segment_direction(az, el)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(u[:, 2], np.sin(el))
    np.testing.assert_allclose(u[:, 0], np.cos(el) * np.cos(az))


def test_reach_is_at_most_two_and_fills_the_ball():
    arm = PaperArm(PaperArmConfig())
    states = np.random.default_rng(1).uniform(0.0, 10000.0, size=(20000, 4))
    norms = np.linalg.norm(arm.hand(states), axis=1)
    assert norms.max() <= 2.0 + 1e-12
    assert norms.max() > 1.99 and norms.min() < 0.05
    # The bounding cube of the reach is the paper's 4.0³ space.
    hands = arm.hand(states)
    assert np.all(np.abs(hands) <= 2.0 + 1e-12)
    assert np.all(hands.max(axis=0) > 1.9) and np.all(hands.min(axis=0) < -1.9)


def test_start_bounds_and_distance():
    arm = PaperArm(PaperArmConfig(start_deg=(200.0, 10.0, 0.0, 360.0), target=(0.5, 0.5, 0.5)))
    np.testing.assert_allclose(arm.start, [200.0 * U, 10.0 * U, 0.0, 10000.0])
    np.testing.assert_array_equal(arm.low, np.zeros(4))
    np.testing.assert_array_equal(arm.high, np.full(4, 10000.0))
    d = arm.distance(arm.start[None])[0]
    assert d == pytest.approx(np.linalg.norm(arm.hand(arm.start[None])[0] - [0.5, 0.5, 0.5]))


def test_the_default_task_is_reachable_and_does_not_start_touching():
    arm = PaperArm(PaperArmConfig())
    assert np.linalg.norm(arm.target) < 2.0, "the target centre must be within reach"
    assert arm.distance(arm.start[None])[0] > arm.radius


def test_segment_touches_sphere_hand_made_segments():
    centre = np.array([1.0, 1.0, 0.0])
    begin = np.array([[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 1.05, 0.0],
                      [0.0, 2.0, 0.0]])
    end = np.array([[0.0, 2.0, 0.0], [3.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.05, 0.0],
                    [0.0, 1.2, 0.0]])
    got = segment_touches_sphere(begin, end, centre, 0.1)
    # Through the centre; away from it; ending 1 unit short; a zero-length segment inside;
    # a segment whose closest point is its end, 1.02 away.
    np.testing.assert_array_equal(got, [True, False, False, True, False])


def test_segment_touches_at_exactly_the_radius():
    begin = np.array([[-1.0, 0.5, 0.0]])
    end = np.array([[1.0, 0.5, 0.0]])
    assert segment_touches_sphere(begin, end, np.zeros(3), 0.5)[0]
    assert not segment_touches_sphere(begin, end, np.zeros(3), 0.4999)[0]


@pytest.mark.parametrize("mode", ["endpoint", "swept"])
def test_measure_swept_vs_endpoint(mode):
    # Target half-way between two hands, on the straight path (2,0,0) → (0,2,0).
    cfg = PaperArmConfig(target=(1.0, 1.0, 0.0), target_radius=0.1, touch_detection=mode)
    arm = PaperArm(cfg)
    before = posture(0, 0, 0, 0)[None]
    after = posture(90, 0, 90, 0)[None]
    hands, distances, touched = arm.measure(after, arm.hand(before))
    np.testing.assert_allclose(hands[0], [0.0, 2.0, 0.0], atol=1e-12)
    assert distances[0] == pytest.approx(np.sqrt(2.0))
    assert touched[0] == (mode == "swept")
    # Landing inside the sphere counts in both modes.
    inside = posture(0, 0, 90, 0)[None]
    hands, distances, touched = arm.measure(inside, arm.hand(before))
    np.testing.assert_allclose(hands[0], [1.0, 1.0, 0.0], atol=1e-12)
    assert distances[0] == pytest.approx(0.0, abs=1e-12) and touched[0]


def test_measure_endpoint_boundary_and_vectorised():
    cfg = PaperArmConfig(target=(2.0, 0.0, 0.0), target_radius=0.42)
    arm = PaperArm(cfg)
    states = np.stack([posture(0, 0, 0, 0), posture(180, 0, 180, 0), posture(0, 0, 0, 90)])
    _, d, touched = arm.measure(states, arm.hand(states))
    np.testing.assert_allclose(d, [0.0, 4.0, np.sqrt(2.0)], atol=1e-12)
    np.testing.assert_array_equal(touched, [True, False, False])

"""reach_rl_ros.envs.armar3: the ARMAR-III arm as a learning environment, on hand-made cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from reach_rl_ros.config import (
    ActionConfig,
    Armar3Config,
    ConfigError,
    ExperimentConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.actions import NormalStreams, retry_inside
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.learners.batch import LearnerBatch

CONFIG = Armar3Config()


@pytest.fixture(scope="module")
def env() -> Armar3Arm:
    return Armar3Arm(CONFIG)


def units(env: Armar3Arm, *deg: float) -> np.ndarray:
    return env.config.to_units(np.array(deg, dtype=float))[None]


def test_units_and_degrees_map_the_bounds_onto_the_kernel_space() -> None:
    low, high = np.array(CONFIG.low_deg), np.array(CONFIG.high_deg)
    np.testing.assert_allclose(CONFIG.to_units(low), 0.0)
    np.testing.assert_allclose(CONFIG.to_units(high), 10000.0)
    mid = (low + high) / 2
    np.testing.assert_allclose(CONFIG.to_degrees(CONFIG.to_units(mid)), mid)


def test_the_hand_is_the_tcp_of_the_solved_posture(env: Armar3Arm) -> None:
    state = units(env, 40.0, 45.0, 60.0, -10.0)
    joints = env.joints(state)[0]
    kin = env.kinematics
    np.testing.assert_allclose(env.hand(state)[0], kin.forward(joints).tcp_position, atol=1e-12)
    # ... and that posture realises the parameters asked for
    np.testing.assert_allclose(np.degrees(kin.forward(joints).parameters),
                               [40.0, 45.0, 60.0, -10.0], atol=1e-4)
    assert np.all(joints >= kin.lower) and np.all(joints <= kin.upper)


def test_start_is_the_configured_posture_near_the_zero_pose(env: Armar3Arm) -> None:
    np.testing.assert_allclose(env.start, CONFIG.to_units(CONFIG.start_deg))
    np.testing.assert_allclose(np.degrees(env.start_joints[:4]), 0.0, atol=2.5)
    hand = env.hand(env.start[None])[0]
    shoulder = env.kinematics.shoulder
    assert hand[2] < shoulder[2] - 0.25  # the arm hangs: hand well below the shoulder
    assert hand[0] > shoulder[0] + 0.3  # forearm forward (REP 103: +x)


def test_feasible_rejects_postures_beyond_the_joint_limits(env: Armar3Arm) -> None:
    reachable = units(env, 40.0, 45.0, 60.0, -10.0)
    beyond = units(env, 120.0, -30.0, 0.0, -120.0)  # upper arm up and back across the body
    ok = env.feasible(np.vstack([reachable, beyond]))
    assert ok.tolist() == [True, False]
    result = env.kinematics.solve(env.parameters(beyond[0]))
    assert not result.reachable and result.limited_joints


def test_retry_replaces_an_unreachable_move_by_a_reachable_random_step(env: Armar3Arm) -> None:
    kin = env.kinematics
    q = env.start_joints.copy()
    q[1] = kin.lower[1]  # shoulder 2 on its limit: many moves from here leave the limits
    state = env.config.to_units(np.degrees(kin.forward(q).parameters))[None]
    assert env.feasible(state)[0]
    rng = np.random.default_rng(3)
    for _ in range(20):  # find a proposal one step away that the joint limits forbid
        proposal = state + 250.0 * rng.normal(size=(1, 4))
        if (np.all((proposal >= env.low) & (proposal <= env.high))
                and not env.feasible(proposal, state)[0]):
            break
    else:
        pytest.fail("no unreachable neighbour found")
    streams = NormalStreams([np.random.default_rng(0)], 4)
    new, tries = retry_inside(state, proposal, env.low, env.high, np.array([0]), streams,
                              250.0, 100, env.feasible)
    assert tries[0] >= 1
    assert env.feasible(new, state)[0]
    np.testing.assert_allclose(np.linalg.norm(new - state), 250.0)


def test_measure_touch_and_distance(env: Armar3Arm) -> None:
    far = units(env, 15.0, 75.0, 90.0, 0.0)
    near = units(env, 45.0, 35.0, 50.0, -15.0)  # hand 4.8 cm from the target centre
    states = np.vstack([far, near])
    hands, dist, touched = env.measure(states, env.hand(states))
    np.testing.assert_allclose(dist, np.linalg.norm(hands - env.target, axis=1))
    assert touched.tolist() == [False, True]
    assert dist[1] <= env.radius < dist[0]


def test_swept_touch_counts_a_step_that_crosses_the_sphere(env: Armar3Arm) -> None:
    swept = Armar3Arm(dataclasses.replace(CONFIG, touch_detection="swept"))
    state = units(swept, 15.0, 75.0, 90.0, 0.0)  # hand 34 cm from the target
    hand = swept.hand(state)
    through = 2 * swept.target[None] - hand  # the step's hand path runs through the centre
    assert swept.measure(state, through)[2].tolist() == [True]
    assert env.measure(state, through)[2].tolist() == [False]  # endpoint: still far away
    assert swept.measure(state, hand)[2].tolist() == [False]  # no movement, no touch


def test_limit_punishment_off_by_default_and_rising_to_its_maximum(env: Armar3Arm) -> None:
    kin = env.kinematics
    inside = units(env, 40.0, 45.0, 60.0, -10.0)
    assert env.limit_punishment(inside).tolist() == [0.0]
    punished = Armar3Arm(dataclasses.replace(CONFIG, limit_punishment_max=20.0))
    assert punished.limit_punishment(inside)[0] == 0.0  # joints far from every limit
    q = punished.start_joints.copy()
    q[1] = kin.lower[1]  # shoulder 2 on its lower limit
    params = kin.forward(q, reference=np.radians([60.0, 75.0, 90.0, 30.0])).parameters
    on_limit = CONFIG.to_units(np.degrees(params))[None]
    assert np.all((on_limit >= 0) & (on_limit <= 10000))
    assert punished.limit_punishment(on_limit)[0] == pytest.approx(20.0, abs=0.5)


def test_a_start_beyond_the_limits_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="start_deg"):
        Armar3Arm(dataclasses.replace(CONFIG, start_deg=(120.0, -30.0, 0.0, -120.0)))


@pytest.mark.parametrize("field, value, needle", [
    ("low_deg", (0.0, 200.0, 0.0, 0.0), "below"),
    ("high_deg", (200.0, 180.0, 180.0, 180.0), "elevation"),
    ("start_deg", (150.0, 75.0, 90.0, 0.0), "outside"),
    ("target", (0.0, float("nan"), 1.0), "finite"),
    ("target_radius", 0.0, "target_radius"),
    ("side", "middle", "side"),
    ("limit_zone", 0.9, "limit_zone"),
])
def test_bad_armar3_config_is_rejected_by_name(field: str, value: object, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        dataclasses.replace(CONFIG, **{field: value})


def _batch(seeds: list[tuple[int, int]]) -> LearnerBatch:
    return LearnerBatch(Armar3Arm(CONFIG), seeds, KernelConfig(count=2000), ActionConfig(),
                        LearningConfig(), RewardConfig(punishment_max=35.0),
                        PathLimitConfig(initial=300))


def test_learning_on_armar3_is_seeded_and_independent_of_the_batch() -> None:
    alone = _batch([(1, 0)]).run(4)
    again = _batch([(1, 0)]).run(4)
    together = _batch([(2, 5), (1, 0)]).run(4)
    for name in ("steps", "reached", "retries", "returns"):
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(again, name)[0])
        np.testing.assert_array_equal(getattr(alone, name)[0], getattr(together, name)[1])


def test_left_arm_mirrors_the_right() -> None:
    right = Armar3Arm(CONFIG)
    mirror = np.array([1.0, -1.0, 1.0])  # through the sagittal plane y = 0 (REP 103)
    left = Armar3Arm(dataclasses.replace(CONFIG, side="left",
                                         target=tuple(np.array(CONFIG.target) * mirror)))
    state = units(right, 40.0, 45.0, 60.0, -10.0)
    np.testing.assert_allclose(left.hand(state)[0], right.hand(state)[0] * mirror, atol=1e-9)


def test_experiment_config_selects_armar3() -> None:
    cfg = ExperimentConfig(env="armar3").with_overrides({"armar3.target_radius": 0.1})
    assert cfg.armar3.target_radius == 0.1
    with pytest.raises(ConfigError, match="env"):
        ExperimentConfig(env="armar4")


def test_rewards_and_border_punishment_on_the_robot(env: Armar3Arm) -> None:
    """Reward D from the robot's own hand distances, and the per-angle punishment near the box
    border, on postures chosen by hand."""
    from reach_rl_ros.core.rewards import constraint_punishment, step_reward

    reward = RewardConfig(structure="D", slope=0.25, punishment_max=35.0)
    start = units(env, 15.0, 75.0, 90.0, 0.0)
    closer = units(env, 30.0, 60.0, 75.0, -5.0)
    touching = units(env, 45.0, 35.0, 50.0, -15.0)
    states = np.vstack([start, closer, touching])
    _, dist, touched = env.measure(states, env.hand(states))
    assert dist[0] > dist[1] > dist[2] and touched.tolist() == [False, False, True]
    r = step_reward(dist[[0, 1, 1]], dist[[1, 0, 2]], touched[[1, 0, 2]], dist[[0, 0, 0]],
                    reward)
    assert r[0] == pytest.approx(0.25 * max(0.0, 3.0 - dist[1]))  # approached: distance reward
    assert r[1] == 0.0  # moved away: nothing
    assert r[2] == 1.0  # touched: the touch reward
    near_border = units(env, 2.0, 75.0, 90.0, 0.0)  # θ 2° from its lower bound 0°
    p = constraint_punishment(np.vstack([start, near_border]), env.low, env.high, reward)
    assert p[0].tolist() == [0.0, 0.0, 0.0, 0.0]
    expected = 35.0 * (1.0 - CONFIG.to_units(np.array([2.0, 75, 90, 0]))[0] / 500.0)
    assert p[1, 0] == pytest.approx(expected) and p[1, 1:].tolist() == [0.0, 0.0, 0.0]

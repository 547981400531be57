"""reach_rl_ros.core.rewards: structures A–E on hand values, Fig. 5's numbers, the punishment."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config import RewardConfig
from reach_rl_ros.core.rewards import (
    constraint_punishment,
    distance_reward,
    resolve_reward,
    step_reward,
    unit_rewards,
)

# Steps (previous distance → current distance, touched?) shared by the structure tables.
PREVIOUS = np.array([2.0, 1.0, 1.0, 1.0, 0.5, 3.6, 1.0])
CURRENT = np.array([1.0, 1.5, 1.0, 1.02, 0.3, 3.5, 0.8])
TOUCHED = np.array([False, False, False, False, True, False, False])
START = np.full(7, 2.0)
#                  approach  away  equal  away·0.02  touch  approach>3  approach 0.2
# distance reward: .25·(3 − x)
DIST = np.array([0.5, 0.375, 0.5, 0.495, 0.675, 0.0, 0.55])


@pytest.mark.parametrize(
    ("structure", "expected"),
    [
        ("A", [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        ("B", DIST),  # no touch reward: the touching step earns its distance reward only
        ("C", [0.5, 0.375, 0.5, 0.495, 1.0, 0.0, 0.55]),
        ("D", [0.5, 0.0, 0.0, 0.0, 1.0, 0.0, 0.55]),
        ("D_const", [0.3, 0.0, 0.0, 0.0, 1.0, 0.3, 0.3]),
        # Moving away by more than the threshold (0.01) is punished by −distance reward.
        ("D_away", [0.5, -0.375, 0.0, -0.495, 1.0, 0.0, 0.55]),
        # E: clip(5·(x − x′)/x₀, 0, 1) with x₀ = 2.
        ("E", [1.0, 0.0, 0.0, 0.0, 1.0, 0.25, 0.5]),
    ],
)
def test_structure_hand_values(structure, expected):
    cfg = RewardConfig(structure=structure, slope=0.25, away_threshold=0.01)
    r = step_reward(PREVIOUS, CURRENT, TOUCHED, START, cfg)
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-12)


def test_d_away_threshold_tolerates_small_retreats():
    cfg = RewardConfig(structure="D_away", slope=0.25, away_threshold=0.05)
    r = step_reward(np.array([1.0, 1.0]), np.array([1.04, 1.06]), np.array([False, False]),
                    np.array([2.0, 2.0]), cfg)
    np.testing.assert_allclose(r, [0.0, -0.25 * (3 - 1.06)])


def test_touch_reward_value_is_configurable():
    cfg = RewardConfig(structure="D", touch_reward=5.0)
    r = step_reward(np.array([1.0]), np.array([0.9]), np.array([True]), np.array([2.0]), cfg)
    assert r[0] == 5.0


@pytest.mark.parametrize("structure", ["A", "C", "D", "D_const", "D_away", "E"])
def test_without_touch_bonus_the_touching_step_earns_the_structures_own_reward(structure):
    on = RewardConfig(structure=structure, slope=0.25, away_threshold=0.01)
    off = RewardConfig(structure=structure, slope=0.25, away_threshold=0.01, touch_bonus=False)
    untouched = np.zeros_like(TOUCHED)
    np.testing.assert_array_equal(step_reward(PREVIOUS, CURRENT, TOUCHED, START, off),
                                  step_reward(PREVIOUS, CURRENT, untouched, START, off))
    r_on = step_reward(PREVIOUS, CURRENT, TOUCHED, START, on)
    assert r_on[4] == 1.0 and step_reward(PREVIOUS, CURRENT, TOUCHED, START, off)[4] != 1.0


def test_e_is_relative_to_the_start_distance():
    cfg = RewardConfig(structure="E", differential_gain=1.0)
    prev, cur, touched = np.array([1.0, 1.0]), np.array([0.9, 0.9]), np.array([False, False])
    r = step_reward(prev, cur, touched, np.array([1.0, 4.0]), cfg)
    np.testing.assert_allclose(r, [0.1, 0.025])


@pytest.mark.parametrize(
    ("slope", "caption"),
    [(1 / 3, 0.86), (1 / 4, 0.65), (1 / 5, 0.52), (1 / 10, 0.26), (1 / 20, 0.13),
     (1 / 50, 0.05)],
)
def test_fig5_caption_reward_at_the_goal_boundary(slope, caption):
    # At the target's surface, x = 0.42 from its centre: slope · (3 − 0.42) = slope · 2.58,
    # which rounds to the value printed in Fig. 5's caption.
    r = distance_reward(np.array([0.42]), RewardConfig(slope=slope))[0]
    assert r == pytest.approx(slope * 2.58, rel=1e-12)
    assert abs(r - caption) <= 0.005 + 1e-12


def test_distance_reward_is_zero_beyond_the_offset():
    cfg = RewardConfig(slope=0.5, distance_offset=3.0)
    np.testing.assert_allclose(distance_reward(np.array([0.0, 1.0, 3.0, 3.5, 10.0]), cfg),
                               [1.5, 1.0, 0.0, 0.0, 0.0])


LOW, HIGH = np.zeros(4), np.full(4, 10000.0)


def test_punishment_zero_beyond_500_units_max_at_border_linear_between():
    cfg = RewardConfig(punishment_max=35.0)
    x = np.array([0.0, 1.0, 100.0, 250.0, 499.0, 500.0, 501.0, 5000.0, 9500.0, 9750.0,
                  10000.0])
    states = np.tile(x[:, None], (1, 4))
    p = constraint_punishment(states, LOW, HIGH, cfg)
    border = np.minimum(x, 10000.0 - x)
    expected = np.where(border < 500.0, 35.0 * (1 - border / 500.0), 0.0)
    np.testing.assert_allclose(p, np.tile(expected[:, None], (1, 4)), rtol=1e-12, atol=1e-12)
    assert p[0, 0] == 35.0 and p[-1, 0] == 35.0
    assert p[3, 0] == pytest.approx(17.5) and p[9, 0] == pytest.approx(17.5)
    assert np.all(p[5:9] == 0.0)
    # Linear: equal steps towards the border add equal punishment.
    inner = constraint_punishment(np.linspace(0.0, 500.0, 11)[:, None], LOW[:1], HIGH[:1], cfg)
    np.testing.assert_allclose(np.diff(inner[:, 0]), -3.5, rtol=1e-9)


def test_punishment_is_per_angle_and_respects_low_and_zone():
    cfg = RewardConfig(punishment_max=10.0, punishment_zone=0.1)
    low, high = np.array([100.0, 0.0]), np.array([2100.0, 1000.0])
    states = np.array([[150.0, 500.0], [2000.0, 0.0], [1100.0, 950.0]])
    p = constraint_punishment(states, low, high, cfg)
    # zone = 0.1·width: 200 units for angle 0, 100 for angle 1.
    np.testing.assert_allclose(p, [[7.5, 0.0], [5.0, 10.0], [0.0, 5.0]])


def test_punishment_off_when_max_is_zero():
    p = constraint_punishment(np.zeros((2, 4)), LOW, HIGH, RewardConfig(punishment_max=0.0))
    assert p.shape == (2, 4) and np.all(p == 0.0)


def test_unit_rewards_per_angle_vs_shared():
    r = np.array([0.5, 1.0])
    p = np.array([[0.0, 17.5, 3.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    per_angle = unit_rewards(r, p, RewardConfig(punishment_mode="per_angle"))
    shared = unit_rewards(r, p, RewardConfig(punishment_mode="shared"))
    np.testing.assert_allclose(per_angle, [[0.5, -17.0, -3.0, 0.5], [1.0, 1.0, 1.0, 1.0]])
    np.testing.assert_allclose(shared, [[-17.0] * 4, [1.0] * 4])


# -- C1 and C2 (Fig. 3's two distance + touch combinations; docs/DECISIONS.md, point 6) ----------
RADIUS = 0.42  # the paper arm's target radius: where touching begins


def test_c1_ramp_reaches_the_touch_reward_at_the_target_boundary():
    cfg = resolve_reward(RewardConfig(structure="C1", slope=0.25), RADIUS)
    assert cfg.structure == "C"
    assert cfg.slope == pytest.approx(1.0 / 2.58)
    r = step_reward(PREVIOUS, CURRENT, TOUCHED, START, cfg)
    # (3 − x) / (3 − 0.42), whatever the configured slope; touching pays 1
    np.testing.assert_allclose(r, [2.0 / 2.58, 1.5 / 2.58, 2.0 / 2.58, 1.98 / 2.58, 1.0, 0.0,
                                   2.2 / 2.58], rtol=0, atol=1e-12)
    # continuous at the boundary: the untouched step just outside earns ≈ the touch reward
    edge = step_reward(np.array([1.0]), np.array([RADIUS]), np.array([False]),
                       np.array([2.0]), cfg)
    assert edge[0] == pytest.approx(1.0)


def test_c1_follows_the_touch_reward_and_the_radius():
    cfg = resolve_reward(RewardConfig(structure="C1", touch_reward=2.0), 1.0)
    assert cfg.slope == pytest.approx(1.0)  # 2 / (3 − 1)
    with pytest.raises(ValueError, match="target radius"):
        resolve_reward(RewardConfig(structure="C1"), None)
    with pytest.raises(ValueError, match="distance_offset"):
        resolve_reward(RewardConfig(structure="C1", distance_offset=0.4), RADIUS)


def test_c2_keeps_its_slope_and_jumps_to_the_touch_reward():
    cfg = resolve_reward(RewardConfig(structure="C2", slope=0.25), RADIUS)
    r = step_reward(PREVIOUS, CURRENT, TOUCHED, START, cfg)
    np.testing.assert_allclose(r, [0.5, 0.375, 0.5, 0.495, 1.0, 0.0, 0.55], rtol=0, atol=1e-12)
    edge = step_reward(np.array([1.0]), np.array([RADIUS]), np.array([False]),
                       np.array([2.0]), cfg)
    assert edge[0] == pytest.approx(0.25 * 2.58)  # 0.645 just outside, 1 on touching


def test_c_is_c2_and_other_structures_pass_unchanged():
    c = RewardConfig(structure="C", slope=0.2)
    c2 = resolve_reward(RewardConfig(structure="C2", slope=0.2), RADIUS)
    assert c2 == c
    for structure in ("A", "B", "C", "D", "D_const", "D_away", "E"):
        cfg = RewardConfig(structure=structure)
        assert resolve_reward(cfg, RADIUS) is cfg
        assert resolve_reward(cfg, None) is cfg


@pytest.mark.parametrize("structure", ["C1", "C2"])
def test_unresolved_c1_c2_are_refused(structure):
    with pytest.raises(ValueError, match="resolve_reward"):
        step_reward(PREVIOUS, CURRENT, TOUCHED, START, RewardConfig(structure=structure))

"""reach_rl_ros.envs.arena2d: the coaching report's arena."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.config import ArenaConfig, ConfigError, ExperimentConfig
from reach_rl_ros.envs import Arena2D
from reach_rl_ros.experiments.protocol import shortest_path_for


def test_the_goal_square_and_the_start() -> None:
    env = Arena2D(ArenaConfig())
    np.testing.assert_array_equal(env.start, [1000.0, 5000.0])
    states = np.array([[7500.0, 7500.0], [7000.0, 8000.0], [6999.0, 7500.0], [1000, 5000]])
    assert env.inside_goal(states).tolist() == [True, True, False, False]
    hands, distance, touched = env.measure(states, env.hand(states))
    assert touched.tolist() == [True, True, False, False]
    np.testing.assert_allclose(hands[0], [3.0, 3.0, 0.0])  # 10000 units = 4.0 lengths
    np.testing.assert_allclose(distance[3], np.hypot(6500, 2500) / 2500)


def test_shortest_path_is_to_the_nearest_corner() -> None:
    config = ExperimentConfig(env="arena2d").with_overrides({"action.step_length": 400.0})
    steps = shortest_path_for(config).steps(400.0)
    assert steps == pytest.approx(np.hypot(6000.0, 2000.0) / 400.0)  # to (7000, 7000)


def test_bad_arena_config_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"arena\.start"):
        ArenaConfig(start=(1000.0, 12000.0))
    with pytest.raises(ConfigError, match="goal_side"):
        ArenaConfig(goal_side=0.0)

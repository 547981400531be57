"""gym.goal_env: the goal-conditioned reaching envs (a target per episode, Dict observations,
a reward of the two goals alone) that SAC with hindsight replay learns on."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import reach_rl_ros  # noqa: F401  (registers the ids)
from reach_rl_ros.config import ConfigError, ExperimentConfig
from reach_rl_ros.config.gym_env import ReachEnvConfig
from reach_rl_ros.gym.envs import PaperArmEnv
from reach_rl_ros.gym.goal_env import (
    SPARSE_MISS,
    SPARSE_TOUCH,
    Armar3ReachGoalEnv,
    PaperArmReachGoalEnv,
)

GOAL_IDS = {"reach_rl_ros/PaperArmReachGoal-v0": PaperArmReachGoalEnv,
            "reach_rl_ros/Armar3ReachGoal-v0": Armar3ReachGoalEnv}


def rollout(env: PaperArmReachGoalEnv, seed: int | None, steps: int = 30,
            options: dict | None = None) -> tuple[list, list, list]:
    """Observations, rewards and infos of ``steps`` steps of fixed actions."""
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    actions = np.random.default_rng(0).uniform(-1, 1, size=(steps, env.dims))
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return observations, rewards, infos


@pytest.mark.parametrize("env_id", sorted(GOAL_IDS))
def test_each_goal_env_passes_gymnasiums_checker_without_a_warning(env_id: str) -> None:
    env = gymnasium.make(env_id)
    assert type(env.unwrapped) is GOAL_IDS[env_id]
    assert env.spec is not None and env.spec.max_episode_steps == 1000
    assert set(env.observation_space.spaces) == {"observation", "achieved_goal",
                                                 "desired_goal"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


@pytest.mark.parametrize("reward", ["sparse", "dense"])
def test_compute_reward_is_the_reward_step_pays(reward: str) -> None:
    env = PaperArmReachGoalEnv(reward=reward)
    touched_seen = False
    for seed in range(6):
        observations, rewards, infos = rollout(env, seed, steps=200)
        for obs, r, info in zip(observations[1:], rewards, infos[1:]):
            again = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            assert float(again) == r
            assert (r == (SPARSE_TOUCH if reward == "sparse" else 1.0)) == info["touched"]
            touched_seen |= info["touched"]
        achieved = np.array([o["achieved_goal"] for o in observations[1:]])
        desired = np.array([o["desired_goal"] for o in observations[1:]])
        batch = env.compute_reward(achieved, desired, [{}] * len(achieved))  # HER's call
        np.testing.assert_array_equal(batch, rewards)
        grid = env.compute_reward(achieved[None].repeat(2, 0), desired[None].repeat(2, 0), None)
        assert grid.shape == (2, len(achieved))
    assert touched_seen, "no rollout touched its target: the touch reward went untested"


def test_an_achieved_goal_given_as_the_goal_is_a_touch() -> None:
    env = PaperArmReachGoalEnv()
    hands = np.random.default_rng(1).uniform(-2, 2, size=(50, 3))
    np.testing.assert_array_equal(env.compute_reward(hands, hands, None), SPARSE_TOUCH)
    far = hands + np.array([env.radius * 1.01, 0.0, 0.0])
    np.testing.assert_array_equal(env.compute_reward(hands, far, None), SPARSE_MISS)


def test_the_dense_reward_is_reach_envs_for_the_same_target() -> None:
    config = ReachEnvConfig(experiment=ExperimentConfig(env="paper-arm"))
    goal = PaperArmReachGoalEnv(config, reward="dense")
    plain = PaperArmEnv(dataclasses.replace(config, reward="dense"))
    target = {"target": np.asarray(plain.task.target)}
    _, goal_rewards, _ = rollout(goal, 4, steps=100, options=target)
    plain.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(len(goal_rewards), 4))
    plain_rewards = [plain.step(a)[1] for a in actions]
    np.testing.assert_allclose(goal_rewards, plain_rewards, rtol=0, atol=1e-12)


def test_targets_are_drawn_per_reset_from_the_seed_and_reproduce() -> None:
    env = PaperArmReachGoalEnv()
    first, again, other = rollout(env, 3), rollout(env, 3), rollout(env, 4)
    for a, b in zip(first[0], again[0]):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    assert first[1] == again[1]
    assert not np.array_equal(first[0][0]["desired_goal"], other[0][0]["desired_goal"])
    targets = [env.reset()[0]["desired_goal"] for _ in range(20)]  # no seed: the stream goes on
    assert len({t.tobytes() for t in targets}) == 20
    start_hand = env.task.hand(env.task.start[None])[0]
    away = np.linalg.norm(np.array(targets) - start_hand, axis=1)
    assert np.all(away >= env.min_start_distance) and np.all(away > env.radius)


def test_a_target_given_in_the_options_is_the_episodes_target() -> None:
    env = PaperArmReachGoalEnv()
    target = np.array([0.5, -0.5, 1.0])
    obs, info = env.reset(seed=0, options={"target": target})
    np.testing.assert_array_equal(obs["desired_goal"], target)
    np.testing.assert_array_equal(env.task.target, target)
    assert info["distance"] == pytest.approx(float(np.linalg.norm(obs["achieved_goal"] - target)))
    obs, _, _, _, info = env.step(np.zeros(4))  # the distance is to the new target
    assert info["distance"] == pytest.approx(float(np.linalg.norm(info["hand"] - target)))
    assert env.reset(seed=0)[0]["desired_goal"].tolist() != target.tolist()  # for one episode
    with pytest.raises(ValueError):
        env.reset(options={"target": np.array([0.0, 0.0, 9.0])})


def test_a_swept_touch_or_an_unknown_reward_is_refused() -> None:
    swept = ExperimentConfig(env="paper-arm").with_overrides(
        {"paper_arm.touch_detection": "swept"})
    with pytest.raises(ConfigError):
        PaperArmReachGoalEnv(ReachEnvConfig(experiment=swept))
    with pytest.raises(ConfigError):
        PaperArmReachGoalEnv(reward="paper")

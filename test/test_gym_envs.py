"""gym.envs and gym.registration: the project's tasks behind Gymnasium's API, on the
experiments' own environment objects."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import reach_rl_ros  # noqa: F401  (registers the ids)
from reach_rl_ros.config import ConfigError, ExperimentConfig
from reach_rl_ros.config.gym_env import ReachEnvConfig
from reach_rl_ros.envs import Arena2D, Armar3Arm, PaperArm
from reach_rl_ros.gym.envs import Arena2DEnv, PaperArmEnv, ReachEnv
from reach_rl_ros.gym.registration import ENV_IDS

ROOT = Path(__file__).resolve().parents[1]
TASKS = {"reach_rl_ros/PaperArm-v0": PaperArm, "reach_rl_ros/Armar3Reach-v0": Armar3Arm,
         "reach_rl_ros/Arena2D-v0": Arena2D}


@pytest.mark.parametrize("env_id", sorted(TASKS))
def test_each_registered_env_passes_gymnasiums_checker_without_a_warning(env_id: str) -> None:
    env = gymnasium.make(env_id)
    assert isinstance(env.unwrapped.task, TASKS[env_id])  # the experiments' object itself
    assert env.spec is not None and env.spec.max_episode_steps == 1000
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_the_ids_register_on_import_of_the_package_alone() -> None:
    script = ("import gymnasium, reach_rl_ros\n"
              "print(sorted(i for i in gymnasium.registry if i.startswith('reach_rl_ros/')))\n"
              "env = gymnasium.make('reach_rl_ros/Arena2D-v0')\n"
              "print(type(env.unwrapped).__name__)\n")
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                         text=True, timeout=120, check=True).stdout.splitlines()
    assert out == [str(sorted(ENV_IDS)), "Arena2DEnv"]


def test_spaces_are_the_posture_box_and_a_normalised_step() -> None:
    env = PaperArmEnv()
    assert env.observation_space.shape == (4,) and env.observation_space.dtype == np.float64
    np.testing.assert_array_equal(env.observation_space.low, np.zeros(4))
    np.testing.assert_array_equal(env.observation_space.high, np.full(4, 10000.0))
    assert env.action_space.shape == (4,)
    np.testing.assert_array_equal(env.action_space.low, -np.ones(4))
    # step 400, at most 1.25 step lengths = 500 units; the scale is the power of two above
    assert env.max_step == 500.0 and env.action_scale == 512.0
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, env.task.start)
    assert info["distance"] == pytest.approx(float(env.task.distance(env.task.start[None])[0]))
    assert Arena2DEnv().observation_space.shape == (2,)


def test_reset_seeding_follows_gymnasium() -> None:
    env = PaperArmEnv()

    def rollout(seed: int | None) -> np.ndarray:
        env.reset(seed=seed)
        return np.array([env.step(np.full(4, 0.5))[0] for _ in range(5)])

    first, again, other = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    continued = rollout(None)  # no seed: the stream goes on rather than restarting
    assert not np.array_equal(continued, first)


def test_a_step_is_the_action_plus_motor_noise_of_the_configured_size() -> None:
    env = PaperArmEnv()
    env.reset(seed=1)
    action = np.array([0.5, -0.25, 0.0, 0.25])
    start = env.task.start.copy()
    moves = []
    for _ in range(400):
        env.reset()
        obs, *_ = env.step(action)
        moves.append(obs - start)
    noise = np.array(moves) - action * env.action_scale
    relative = np.linalg.norm(noise, axis=1).mean() / np.linalg.norm(action * 512.0)
    assert relative == pytest.approx(0.07, rel=0.1)  # action.noise_fraction
    quiet = ReachEnvConfig(ExperimentConfig().with_overrides({"action.noise_fraction": 0.0}))
    env = PaperArmEnv(quiet)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.step(action)[0], start + action * 512.0)


def test_a_step_longer_than_the_limit_is_shortened_to_it() -> None:
    quiet = ReachEnvConfig(ExperimentConfig().with_overrides({"action.noise_fraction": 0.0}))
    env = PaperArmEnv(quiet)
    env.reset(seed=0)
    obs, *_ = env.step(np.ones(4))  # 1024 units long
    assert np.linalg.norm(obs - env.task.start) == pytest.approx(500.0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0]))


def test_a_move_out_of_the_box_is_retried_inside_from_the_same_posture() -> None:
    corner = ExperimentConfig().with_overrides({"paper_arm.start_deg": [1.0, 1.0, 1.0, 1.0]})
    env = PaperArmEnv(ReachEnvConfig(corner))
    start, _ = env.reset(seed=2)
    obs, _, _, _, info = env.step(-np.ones(4))  # straight out of the box
    assert info["retries"] >= 1
    assert env.observation_space.contains(obs)
    assert np.linalg.norm(obs - start) == pytest.approx(400.0)  # a random step of one length


def test_touching_the_target_terminates_with_the_touch_reward() -> None:
    env = PaperArmEnv(ReachEnvConfig(ExperimentConfig().with_overrides({
        "paper_arm.target_radius": 3.0})))  # the whole reach is inside the target
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert terminated and not truncated and info["is_success"] and info["touched"]
    assert reward == 1.0 and info["step_reward"] == 1.0


def test_paper_reward_is_the_step_reward_less_the_largest_border_punishment() -> None:
    near_border = ExperimentConfig().with_overrides({
        "paper_arm.start_deg": [5.0, 200.0, 200.0, 200.0], "action.noise_fraction": 0.0,
        "reward.structure": "B", "reward.punishment_max": 35.0})
    env = PaperArmEnv(ReachEnvConfig(near_border))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.0, 0.2, 0.0, 0.0]))
    step = info["step_reward"]
    assert step == pytest.approx(0.25 * max(0.0, 3.0 - info["distance"]))  # reward B
    units = info["unit_rewards"]
    assert units[0] < step and np.all(units[1:] == step)  # only angle 0 is near its border
    assert reward == pytest.approx(units.min())


def test_dense_reward_is_minus_the_distance() -> None:
    env = gymnasium.make("reach_rl_ros/PaperArm-v0", reward="dense")
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(np.zeros(4))
    assert not terminated and reward == pytest.approx(-info["distance"])
    np.testing.assert_array_equal(info["unit_rewards"], np.full(4, reward))


def test_armar3_rejects_postures_beyond_the_joint_limits_like_the_borders() -> None:
    env = gymnasium.make("reach_rl_ros/Armar3Reach-v0").unwrapped
    assert isinstance(env, ReachEnv)
    env.reset(seed=0)
    retries = 0
    for _ in range(60):
        obs, _, terminated, _, info = env.step(np.array([-1.0, 0.0, -1.0, 0.0]))
        retries += info["retries"]
        assert env.task.feasible(obs[None])[0]
        if terminated:
            break
    assert retries > 0


def test_a_config_for_another_arm_or_render_mode_is_refused() -> None:
    with pytest.raises(ConfigError, match="arena2d"):
        PaperArmEnv(ReachEnvConfig(ExperimentConfig(env="arena2d")))
    with pytest.raises(ConfigError, match="reward"):
        ReachEnvConfig(reward="sparse")
    with pytest.raises(ValueError, match="render"):
        PaperArmEnv(render_mode="human")
    with pytest.raises(gymnasium.error.ResetNeeded):
        PaperArmEnv().step(np.zeros(4))


def test_config_overrides_reach_the_task() -> None:
    config = ReachEnvConfig().with_overrides({"reward": "dense", "paper_arm.target_radius": 0.5,
                                              "max_step_lengths": 2.0})
    assert config.reward == "dense" and config.max_step_lengths == 2.0
    assert config.experiment.paper_arm.target_radius == 0.5
    assert PaperArmEnv(config).action_scale == 1024.0

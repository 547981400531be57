"""gym.agent: the kernel learner on the registered Gymnasium envs is `reach-rl experiment`'s
learner, trial for trial, and a usable learn/predict agent."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import reach_rl_ros  # noqa: F401  (registers the ids)
from reach_rl_ros.cli import main
from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.config.gym_env import ReachEnvConfig
from reach_rl_ros.gym.agent import KernelAgent

CASES = {
    "paper-arm": ("reach_rl_ros/PaperArm-v0", 3, ["--set", "kernels.count=3000"]),
    "arena2d": ("reach_rl_ros/Arena2D-v0", 2, ["--set", "kernels.activation=gaussian",
                                              "--set", "kernels.count=500"]),
    "armar3": ("reach_rl_ros/Armar3Reach-v0", 1, ["--set", "kernels.count=2000",
                                                 "--set", "path_limit.initial=150",
                                                 "--set", "armar3.limit_punishment_max=20"]),
}


@pytest.mark.parametrize("arm", sorted(CASES))
def test_learn_on_a_registered_env_is_reach_rl_experiment_trial_for_trial(
        arm: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    env_id, repeats, extra = CASES[arm]
    out = tmp_path / "result.json"
    assert main(["experiment", "--env", arm, "--repeats", str(repeats), "--train-trials", "6",
                 "--test-trials", "4", "--seed", "7", "--jobs", "1", "--quiet",
                 "--set", "protocol.learn_during_test=false", "--out", str(out), *extra]) == 0
    data = json.loads(out.read_text())
    config = ExperimentConfig.from_dict(data["config"])
    learn = np.array([True] * 6 + [False] * 4)
    for run in data["runs"]:
        env = gymnasium.make(env_id, config=ReachEnvConfig(experiment=config),
                             max_episode_steps=100_000)  # the learner's own limit governs
        agent = KernelAgent(env, seed=tuple(run["seed"]), paper_stream=True)
        results = agent.learn(env, 10, learn=learn)
        got = [(r.phase == "train", r.steps, r.reached, r.path_limit, r.returns)
               for r in results]
        want = [(True, t["steps"], t["reached"], t["path_limit"], t["return"])
                for t in run["trials"]]
        assert got == want, f"{arm} repeat {run['repeat']}"
    assert any(t["reached"] for run in data["runs"] for t in run["trials"])


def _learned_agent(episodes: int = 30) -> tuple[gymnasium.Env, KernelAgent, list]:
    env = gymnasium.make("reach_rl_ros/PaperArm-v0")
    agent = KernelAgent(env, seed=2)
    return env, agent, agent.learn(env, episodes, seed=5)


def test_learning_with_the_envs_own_noise_learns_and_is_seeded() -> None:
    env, _, results = _learned_agent()
    last = results[-10:]
    assert sum(r.reached for r in last) >= 9
    assert np.mean([r.steps for r in last]) < results[0].steps / 3
    again = KernelAgent(env, seed=2).learn(env, 30, seed=5)
    assert [r.steps for r in again] == [r.steps for r in results]
    other = KernelAgent(env, seed=2).learn(env, 30, seed=6)  # other noise, same learner
    assert [r.steps for r in other] != [r.steps for r in results]


def test_predict_is_the_frozen_learners_step_along_a_trial() -> None:
    env, agent, _ = _learned_agent()
    learner = agent.learner
    obs, info = env.reset(seed=11)
    learner.begin_trial(obs, info["distance"], learn=False)
    state = None
    compared = 0
    for _ in range(40):
        action, state = agent.predict(obs, state, deterministic=True)
        step = learner.intend()
        if learner.policy_step(obs[None])[1][0]:  # the learner's own step, not a random one
            np.testing.assert_allclose(action * agent.action_scale, step, rtol=1e-12)
            compared += 1
        obs, _, _, _, info = env.step(step / agent.action_scale)
        if learner.observe(obs, info["distance"], info["touched"],
                           rewards=(info["step_reward"], info["unit_rewards"])) is not None:
            break
    assert compared >= 5
    batch, states = agent.predict(np.stack([obs, obs]), deterministic=True)
    assert batch.shape == (2, 4) and states.shape == (2, 8)


def test_predict_explores_only_when_asked_and_without_touching_the_learner() -> None:
    env = gymnasium.make("reach_rl_ros/PaperArm-v0")
    agent = KernelAgent(env, seed=0)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, deterministic=True)
    np.testing.assert_array_equal(action, np.zeros(4))  # nothing learned: no step
    before = agent.learner.streams.learner_stream(0).position
    action, _ = agent.predict(obs)
    assert np.linalg.norm(action * 512.0) == pytest.approx(0.6 * 400.0)
    assert agent.learner.streams.learner_stream(0).position == before


def test_weights_round_trip(tmp_path: Path) -> None:
    env, agent, _ = _learned_agent(10)
    agent.save(tmp_path / "w.npz")
    fresh = KernelAgent(env, seed=2)
    fresh.load(tmp_path / "w.npz")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(fresh.predict(obs, deterministic=True)[0],
                                  agent.predict(obs, deterministic=True)[0])


def test_the_agent_refuses_other_envs_and_bad_arguments() -> None:
    with pytest.raises(TypeError, match="reach_rl_ros"):
        KernelAgent(gymnasium.make("CartPole-v1"))
    env = gymnasium.make("reach_rl_ros/Arena2D-v0")
    agent = KernelAgent(env, seed=0)
    with pytest.raises(ValueError, match="one flag per episode"):
        agent.learn(env, 3, learn=np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="longer than"):
        KernelAgent(env, ExperimentConfig(env="arena2d").with_overrides(
            {"action.step_length": 900.0}))

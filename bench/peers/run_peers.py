"""SAC, PPO and TD3 (Stable-Baselines3) side by side with the kernel learner, on one registered
reach env, several seeds each, in one command.

Per run it measures the episodes and environment steps until the rolling success rate over
10 episodes first reaches 90 % ("never" within the budget), the final path length over the
shortest path (the successful ones among the last 10 training episodes, and a 10-episode
evaluation after training), and the wall-clock seconds of training. The deep learners train on
the env's paper reward (reward D with the constraint punishment, as the env pays it) and on
its dense reward; the kernel learner on the paper reward, which is its method.

    ../venv-peers/bin/python -m bench.peers.run_peers --env-steps 5000 --jobs 2   # RESULTS.md
    ../venv-peers/bin/python -m bench.peers.run_peers --quick     # 3 min: does it run?
    python -m bench.peers.run_peers --table bench/peers/peers.json  # the table; no SB3 needed

Needs the ``[peers]`` extra (stable-baselines3, torch): run it from the repository root in a
venv that has them (README, "Peers: SB3 side by side"). Without them it stops with a message.
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

import reach_rl_ros  # noqa: F401  (registers the env ids)
from bench.peers.metrics import (
    FINAL_EPISODES,
    SUCCESS_THRESHOLD,
    SUCCESS_WINDOW,
    EpisodeLog,
    env_steps_to_episode,
    episodes_to_success,
    final_path_ratio,
    median_or_none,
)
from bench.peers.recording import EpisodeRecorder
from reach_rl_ros.experiments.protocol import shortest_path_for
from reach_rl_ros.gym.agent import KernelAgent

ROOT = Path(__file__).resolve().parents[2]
DEEP_LEARNERS = ("sac", "ppo", "td3")
LEARNERS = ("kernel", *DEEP_LEARNERS)
REWARDS = ("paper", "dense")
MISSING_PEERS = (
    "bench/peers needs Stable-Baselines3 and torch, which this Python does not have "
    "(missing: {name}). Install them in a separate venv with the package's [peers] extra, "
    "e.g. python3.11 -m venv ../venv-peers && ../venv-peers/bin/pip install -r requirements.txt "
    "-e '.[peers]' (README, \"Peers: SB3 side by side\", says how to get torch's CPU-only "
    "build), then run ../venv-peers/bin/python -m bench.peers.run_peers from the repository "
    "root.")

DEEP_SETTINGS: dict[str, dict[str, Any]] = {
    "sac": {},
    "ppo": {},
    "td3": {"action_noise_sigma": 0.1},
}
"""Settings given to SB3 on top of its defaults (γ = 0.99 for all three). TD3 has no
exploration noise by default; 0.1 of the action range is the value of SB3's own TD3 example.
``--set algo.name=value`` changes or adds one (the tuning pass in docs/RESULTS.md)."""


@dataclass(frozen=True)
class Budget:
    """What one run may spend: it stops after ``episodes`` episodes or ``env_steps`` steps,
    whichever comes first. ``time_limit`` truncates a deep learner's episode (the kernel
    learner ends its own episodes by eq. 7, within the env's registered 1000 steps). 5000
    steps is what five seeds of SAC on both rewards fit in half an hour on two shared cores."""

    episodes: int = 150
    env_steps: int = 5000
    time_limit: int = 200
    eval_episodes: int = FINAL_EPISODES


@dataclass(frozen=True)
class RunSpec:
    """One learner on one reward with one seed."""

    learner: str
    reward: str
    seed: int
    env_id: str
    budget: Budget
    settings: dict[str, Any] = field(default_factory=dict)


def require_peers() -> dict[str, str]:
    """The versions of SB3 and torch; SystemExit with what to install if either is missing."""
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise SystemExit(MISSING_PEERS.format(name=exc.name or str(exc))) from None
    return {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def optimal_steps(env_id: str) -> float:
    """The shortest path from the start to a touching posture, in steps of the env's step
    length (what the experiments divide by for "× optimal")."""
    env = gymnasium.make(env_id)
    inner = env.unwrapped
    shortest = shortest_path_for(inner.config.experiment)
    return float(shortest.steps(inner.action_model.step_length))


# -- one run ---------------------------------------------------------------------------------

def kernel_run(spec: RunSpec) -> tuple[EpisodeLog, float, EpisodeLog]:
    """The kernel learner on the registered env (paper reward, the env's own noise): one
    episode at a time until the budget is spent; then ``eval_episodes`` more, learning on,
    as the paper tests. Returns the training log, its seconds and the evaluation log."""
    if spec.reward != "paper":
        raise ValueError("the kernel learner learns from the paper's reward structure")
    env = gymnasium.make(spec.env_id)
    agent = KernelAgent(env, seed=spec.seed)
    log = EpisodeLog()
    started = time.perf_counter()
    while len(log) < spec.budget.episodes and log.env_steps < spec.budget.env_steps:
        (result,) = agent.learn(env, 1, seed=spec.seed if not log.steps else None)
        log.add(result.steps, result.reached)
    seconds = time.perf_counter() - started
    evaluation = EpisodeLog()
    for result in agent.learn(env, spec.budget.eval_episodes):
        evaluation.add(result.steps, result.reached)
    return log, seconds, evaluation


def deep_env(env_id: str, reward: str, time_limit: int, log: EpisodeLog | None = None
             ) -> gymnasium.Env:
    """The env as a deep learner gets it: ``reward``, episodes truncated at ``time_limit``,
    every finished episode logged, and the posture rescaled to [-1, 1] (the env's own units
    run to 10000, which an MLP should not see raw)."""
    env = gymnasium.make(env_id, reward=reward, max_episode_steps=time_limit)
    env = EpisodeRecorder(env, log)
    return gymnasium.wrappers.RescaleObservation(env, -1.0, 1.0)


def sb3_model(algo: str, env: gymnasium.Env, seed: int, settings: dict[str, Any]) -> Any:
    """An SB3 model of ``algo`` on ``env``, on the CPU, with ``settings`` over SB3's defaults
    (``action_noise_sigma`` becomes TD3's/SAC's Gaussian action noise)."""
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise

    kwargs = copy.deepcopy(settings)  # SB3 adds its own keys to policy_kwargs
    sigma = kwargs.pop("action_noise_sigma", None)
    if sigma is not None:
        dims = env.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(dims), float(sigma) * np.ones(dims))
    algorithm = {"sac": SAC, "ppo": PPO, "td3": TD3}[algo]
    return algorithm("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kwargs)


def deep_run(spec: RunSpec) -> tuple[EpisodeLog, float, EpisodeLog]:
    """An SB3 learner trained until the budget is spent (SB3's StopTrainingOnMaxEpisodes
    for the episodes, ``total_timesteps`` for the steps), then ``eval_episodes`` episodes
    with its deterministic policy on a fresh env, as SB3 evaluates."""
    import torch
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    torch.set_num_threads(1)  # the bench shares two cores; one run, one thread
    log = EpisodeLog()
    env = deep_env(spec.env_id, spec.reward, spec.budget.time_limit, log)
    model = sb3_model(spec.learner, env, spec.seed, spec.settings)
    stop = StopTrainingOnMaxEpisodes(max_episodes=spec.budget.episodes, verbose=0)
    started = time.perf_counter()
    model.learn(total_timesteps=spec.budget.env_steps, callback=stop)
    seconds = time.perf_counter() - started
    evaluation = EpisodeLog()
    test_env = deep_env(spec.env_id, spec.reward, spec.budget.time_limit, evaluation)
    obs, _ = test_env.reset(seed=10_000 + spec.seed)
    while len(evaluation) < spec.budget.eval_episodes:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = test_env.step(action)
        if terminated or truncated:
            obs, _ = test_env.reset()
    return log, seconds, evaluation


def run_one(spec: RunSpec, optimal: float) -> dict[str, Any]:
    """One run, scored: the row of the results JSON."""
    runner = kernel_run if spec.learner == "kernel" else deep_run
    log, seconds, evaluation = runner(spec)
    episode = episodes_to_success(log.reached)
    return {
        "learner": spec.learner, "reward": spec.reward, "seed": spec.seed,
        "settings": spec.settings,
        "episodes": len(log), "env_steps": log.env_steps, "seconds": seconds,
        "episodes_to_90": episode,
        "env_steps_to_90": env_steps_to_episode(log.steps, episode),
        "final_path_ratio": final_path_ratio(log, optimal),
        "final_success": float(np.mean(log.reached[-FINAL_EPISODES:])) if len(log) else None,
        "eval_success": float(np.mean(evaluation.reached)),
        "eval_path_ratio": final_path_ratio(evaluation, optimal, last=len(evaluation)),
        "steps": log.steps, "reached": log.reached,
    }


# -- the bench -------------------------------------------------------------------------------

def conditions(learners: Sequence[str], rewards: Sequence[str]) -> list[tuple[str, str]]:
    """(learner, reward) pairs: every deep learner on every reward, the kernel learner on the
    paper reward only."""
    pairs = []
    for learner in learners:
        for reward in rewards:
            if learner == "kernel" and reward != "paper":
                continue
            pairs.append((learner, reward))
    if "kernel" in learners and "paper" not in rewards:
        pairs.insert(0, ("kernel", "paper"))
    return pairs


def summary_rows(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (learner, reward): how many seeds reached 90 %, and the medians over seeds."""
    rows = []
    keys = sorted({(r["learner"], r["reward"]) for r in runs},
                  key=lambda k: (LEARNERS.index(k[0]), REWARDS.index(k[1])))
    for learner, reward in keys:
        group = [r for r in runs if (r["learner"], r["reward"]) == (learner, reward)]
        reached = [r["episodes_to_90"] for r in group if r["episodes_to_90"] is not None]
        rows.append({
            "learner": learner, "reward": reward, "seeds": len(group),
            "seeds_reaching_90": len(reached),
            "episodes_to_90_median": median_or_none(reached),
            "episodes_to_90_range": [min(reached), max(reached)] if reached else None,
            "env_steps_to_90_median": median_or_none([r["env_steps_to_90"] for r in group]),
            "final_success_median": median_or_none([r["final_success"] for r in group]),
            "final_path_ratio_median": median_or_none([r["final_path_ratio"] for r in group]),
            "eval_success_median": median_or_none([r["eval_success"] for r in group]),
            "eval_path_ratio_median": median_or_none([r["eval_path_ratio"] for r in group]),
            "episodes_median": median_or_none([r["episodes"] for r in group]),
            "env_steps_median": median_or_none([r["env_steps"] for r in group]),
            "seconds_median": median_or_none([r["seconds"] for r in group]),
        })
    return rows


def number(value: float | None, digits: int = 0) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """The summary as the table in docs/RESULTS.md."""
    lines = [
        "| learner | reward | seeds at 90 % | episodes to 90 %, median (range) | env steps to "
        "90 %, median | final success (last 10) | final path / shortest (last 10) | "
        "eval success | eval path / shortest | env steps run | s per run |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        span = r["episodes_to_90_range"]
        episodes = ("never" if span is None else
                    f"{number(r['episodes_to_90_median'])} ({span[0]}–{span[1]})")
        reward = "D + punishment (paper)" if r["reward"] == "paper" else "dense"
        lines.append(
            f"| {r['learner'].upper() if r['learner'] != 'kernel' else 'kernel'} | {reward} | "
            f"{r['seeds_reaching_90']} of {r['seeds']} | {episodes} | "
            f"{number(r['env_steps_to_90_median'])} | "
            f"{number(None if r['final_success_median'] is None else 100 * r['final_success_median'])} % | "  # noqa: E501
            f"{number(r['final_path_ratio_median'], 2)} | "
            f"{number(None if r['eval_success_median'] is None else 100 * r['eval_success_median'])} % | "  # noqa: E501
            f"{number(r['eval_path_ratio_median'], 2)} | {number(r['env_steps_median'])} | "
            f"{number(r['seconds_median'], 1)} |")
    return "\n".join(lines)


def parse_settings(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``algo.name=value`` items over :data:`DEEP_SETTINGS` (values as Python literals)."""
    settings = {algo: dict(values) for algo, values in DEEP_SETTINGS.items()}
    for item in items:
        key, sep, text = item.partition("=")
        algo, dot, name = key.partition(".")
        if not sep or not dot or algo not in settings or not name:
            raise SystemExit(f"--set takes algo.name=value with algo one of "
                             f"{', '.join(DEEP_LEARNERS)}, got {item!r}")
        try:
            settings[algo][name] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            settings[algo][name] = text
    return settings


def run_bench(specs: Sequence[RunSpec], optimal: float, jobs: int,
              finished: Callable[[list[dict[str, Any]]], None] | None = None
              ) -> list[dict[str, Any]]:
    """Every run, in order; ``jobs`` > 1 runs them in worker processes. ``finished`` is told
    the runs so far after each one (the bench writes its JSON then, so that a bench cut
    short keeps what it measured)."""
    runs: list[dict[str, Any]] = []

    def done(run: dict[str, Any]) -> None:
        runs.append(run)
        report_progress(len(runs), len(specs), run)
        if finished is not None:
            finished(runs)

    if jobs <= 1:
        for spec in specs:
            done(run_one(spec, optimal))
        return runs
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for future in [pool.submit(run_one, spec, optimal) for spec in specs]:
            done(future.result())
    return runs


def report_progress(done: int, total: int, run: dict[str, Any]) -> None:
    to_90 = run["episodes_to_90"]
    print(f"[{done}/{total}] {run['learner']:6s} {run['reward']:5s} seed {run['seed']}: "
          f"{run['episodes']} episodes, {run['env_steps']} steps, 90 % "
          f"{'never' if to_90 is None else f'at episode {to_90}'}, "
          f"{run['seconds']:.1f} s", flush=True)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="reach_rl_ros/PaperArm-v0")
    parser.add_argument("--learners", default="kernel,sac,ppo",
                        help=f"comma-separated, of {', '.join(LEARNERS)}")
    parser.add_argument("--rewards", default="paper,dense",
                        help="the deep learners' rewards, of paper, dense")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=Budget.episodes)
    parser.add_argument("--env-steps", type=int, default=Budget.env_steps)
    parser.add_argument("--time-limit", type=int, default=Budget.time_limit,
                        help="a deep learner's episode is truncated after this many steps")
    parser.add_argument("--set", action="append", default=[], metavar="ALGO.NAME=VALUE",
                        help="an SB3 setting over the defaults (repeatable)")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--quick", action="store_true",
                        help="2 seeds, 12 episodes, 1500 steps: checks that the bench runs")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "peers" / "peers.json")
    parser.add_argument("--figure", type=Path, default=None,
                        help="also draw the learning curves here (bench.peers.plot)")
    parser.add_argument("--table", type=Path, default=None, metavar="RESULTS_JSON",
                        help="only print the table of an earlier run's JSON (needs no SB3)")
    args = parser.parse_args(argv)
    if args.table is not None:
        runs = json.loads(args.table.read_text(encoding="utf-8"))["runs"]
        print(markdown_table(summary_rows(runs)))
        return
    learners = [x for x in args.learners.split(",") if x]
    rewards = [x for x in args.rewards.split(",") if x]
    unknown = sorted(set(learners) - set(LEARNERS)) + sorted(set(rewards) - set(REWARDS))
    if unknown:
        parser.error(f"unknown learner or reward: {', '.join(unknown)}")
    versions = require_peers()
    settings = parse_settings(args.set)
    if args.quick:
        args.seeds, args.episodes, args.env_steps = 2, 12, 1500
    budget = Budget(episodes=args.episodes, env_steps=args.env_steps, time_limit=args.time_limit)
    optimal = optimal_steps(args.env)
    # seed by seed, so that a bench cut short has every condition on its first seeds
    specs = [RunSpec(learner, reward, seed, args.env, budget, settings.get(learner, {}))
             for seed in range(args.seeds) for learner, reward in conditions(learners, rewards)]
    started = time.perf_counter()
    header = {
        "command": " ".join(["python -m bench.peers.run_peers",
                             *(sys.argv[1:] if argv is None else argv)]),
        "quick": args.quick, "env": args.env, "seeds": args.seeds, "budget": asdict(budget),
        "success_window": SUCCESS_WINDOW, "success_threshold": SUCCESS_THRESHOLD,
        "final_episodes": FINAL_EPISODES, "optimal_steps": optimal,
        "settings": {k: v for k, v in settings.items() if k in learners},
        "versions": versions, "cpus": os.cpu_count(), "jobs": args.jobs,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)

    def write(runs: list[dict[str, Any]]) -> dict[str, Any]:
        result = {**header, "complete": len(runs) == len(specs),
                  "total_seconds": time.perf_counter() - started,
                  "summary": summary_rows(runs), "runs": runs}
        args.out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
        return result

    result = write(run_bench(specs, optimal, args.jobs, finished=write))
    rows = result["summary"]
    print(markdown_table(rows))
    print(f"optimal_steps {optimal:.2f}; {result['total_seconds']:.0f} s; wrote {args.out}")
    if args.figure is not None:
        from bench.peers.plot import plot_learning_curves

        plot_learning_curves(result, args.figure)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()

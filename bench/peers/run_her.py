"""SAC with hindsight experience replay (SB3's HerReplayBuffer) on the goal-conditioned reach
env, trained on the budget of a ``reach-rl generalize`` run and then met with that run's
held-out targets: the peer of docs/RESULTS.md, "Reaching targets never trained on".

Per seed: SAC trains on ``reach_rl_ros/Armar3ReachGoal-v0`` (or the paper arm's), a new
target drawn per episode from the reachable workspace, until it has run the episodes or the
env steps of the budget, whichever comes first; its training episodes are truncated at
``--time-limit`` steps. Then every held-out target of that seed, drawn exactly as
``reach-rl generalize`` draws it (:func:`~reach_rl_ros.experiments.generalize.held_out_targets`),
gets one episode of the deterministic policy, cut at our learner's first-trial path limit
(1000 steps): the "first trial". Its steps over the target's shortest path
(:func:`~reach_rl_ros.experiments.generalize.optimal_steps`, or read from a generalize JSON
of the same seeds, which it checks target by target) and the seconds are kept; the summary is
generalize's own (:func:`~reach_rl_ros.experiments.generalize.summarise`).

    ../venv-peers/bin/python -m bench.peers.run_her --env armar3 --seeds 5 --env-steps 17803 \\
        --generalize bench/peers/her/generalize_armar3_s0-4.json --out bench/peers/her/armar3.json
    python -m bench.peers.run_her --table bench/peers/her/armar3.json \\
        --generalize bench/peers/her/generalize_armar3_s0-4.json      # the table; no SB3 needed

(docs/RESULTS.md has the exact commands of its table.) The results live in bench/peers/her/,
apart from run_peers' JSONs, whose layout they do not share.

Needs the ``[peers]`` extra (README, "Peers: SB3 side by side"), as run_peers does.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

import reach_rl_ros  # noqa: F401  (registers the env ids)
from bench.peers.metrics import EpisodeLog
from bench.peers.recording import EpisodeRecorder
from bench.peers.run_peers import parse_settings, require_peers
from reach_rl_ros.config import ExperimentConfig, GeneralizeConfig
from reach_rl_ros.experiments.generalize import (
    aim,
    held_out_targets,
    optimal_steps,
    summarise,
)
from reach_rl_ros.experiments.protocol import make_env

ROOT = Path(__file__).resolve().parents[2]
GOAL_ENVS = {"armar3": "reach_rl_ros/Armar3ReachGoal-v0",
             "paper-arm": "reach_rl_ros/PaperArmReachGoal-v0"}
LEARNER = "sac_her"
"""The key of this learner's rows, beside generalize's "field" and "per_target"."""
EVAL_SEED_OFFSET = 10_000
"""The evaluation env's seed is this plus the run's (its motor noise; not the training's)."""
HER_SETTINGS: dict[str, Any] = {"n_sampled_goal": 4, "goal_selection_strategy": "future"}
"""HerReplayBuffer's settings: SB3's defaults, written out (4 relabelled goals per real one,
drawn from the same episode's future)."""


@dataclass(frozen=True)
class HerBudget:
    """What SAC may spend: ``episodes`` training episodes or ``env_steps`` steps, whichever
    comes first. 400 episodes are generalize's 20 targets × 20 trials; the steps are what our
    field learner took for them (measured: generalize's ``train_steps``)."""

    episodes: int = 400
    env_steps: int = 30_000
    time_limit: int = 200


def posture_scaled(env: gymnasium.Env) -> gymnasium.Env:
    """The posture observation rescaled from the kernel box to [-1, 1] (an MLP should not see
    units up to 10000); the goals stay in metres, already of order one."""
    box = env.observation_space["observation"]
    low, high = np.asarray(box.low, dtype=float), np.asarray(box.high, dtype=float)
    scaled = dict(env.observation_space.spaces)
    scaled["observation"] = spaces.Box(-1.0, 1.0, shape=box.shape, dtype=np.float64)

    def rescale(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**obs, "observation": 2.0 * (obs["observation"] - low) / (high - low) - 1.0}

    return gymnasium.wrappers.TransformObservation(env, rescale, spaces.Dict(scaled))


def goal_env(arm: str, time_limit: int, log: EpisodeLog | None = None) -> gymnasium.Env:
    """The goal env as SAC sees it: episodes cut at ``time_limit``, each finished one logged,
    the posture rescaled; sparse reward (0 at the touch, −1 otherwise)."""
    env = gymnasium.make(GOAL_ENVS[arm], max_episode_steps=time_limit)
    return posture_scaled(EpisodeRecorder(env, log))


def train(arm: str, seed: int, budget: HerBudget, settings: dict[str, Any]
          ) -> tuple[Any, EpisodeLog, float]:
    """SAC + HER trained on random targets until the budget is spent: the model, its training
    episodes and seconds. ``learning_starts`` is one full episode at least (HER samples only
    from finished episodes)."""
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    torch.set_num_threads(1)  # two shared cores; one run, one thread
    log = EpisodeLog()
    env = goal_env(arm, budget.time_limit, log)
    kwargs = {"learning_starts": max(100, budget.time_limit), **settings}
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs=dict(HER_SETTINGS), seed=seed, device="cpu", verbose=0,
                **kwargs)
    stop = StopTrainingOnMaxEpisodes(max_episodes=budget.episodes, verbose=0)
    started = time.perf_counter()
    model.learn(total_timesteps=budget.env_steps, callback=stop)
    return model, log, time.perf_counter() - started


def first_trials(model: Any, arm: str, seed: int, targets: np.ndarray,
                 optimal: Sequence[float], path_limit: int) -> list[dict[str, Any]]:
    """One deterministic episode per held-out target, cut at ``path_limit``: generalize's rows
    (one trial each, so "reached" and "steps" hold the first trial alone)."""
    log = EpisodeLog()
    env = goal_env(arm, path_limit, log)
    rows = []
    for j, (target, best) in enumerate(zip(targets, optimal)):
        obs, _ = env.reset(seed=EVAL_SEED_OFFSET + seed if j == 0 else None,
                           options={"target": target})
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
        steps, reached = log.steps[-1], log.reached[-1]
        rows.append({"target": np.asarray(target).tolist(), "optimal_steps": float(best),
                     LEARNER: {"first_reached": reached, "first_steps": steps,
                               "first_over_optimal": steps / best if best > 0 else float("nan"),
                               "reached": [reached], "steps": [steps]}})
    return rows


def held_out(arm: str, seed: int, test_targets: int, known: dict[int, dict[str, Any]]
             ) -> tuple[np.ndarray, list[float]]:
    """The seed's held-out targets, as generalize draws them, and their shortest paths in
    steps: from ``known`` (a generalize JSON's runs by seed) when it has the seed, checked
    to be the same targets; computed otherwise."""
    config = ExperimentConfig(env=arm)
    env = make_env(config)
    targets = held_out_targets(env, GeneralizeConfig(test_targets=test_targets), seed)
    run = known.get(seed)
    if run is not None and len(run["test"]) >= test_targets:
        stored = np.array([row["target"] for row in run["test"][:test_targets]])
        if not np.array_equal(stored, targets):
            raise SystemExit(f"seed {seed}: the generalize JSON's held-out targets are not the "
                             f"ones drawn here (another config or version?)")
        return targets, [float(row["optimal_steps"]) for row in run["test"][:test_targets]]
    optimal = []
    for target in targets:
        aim(env, target)
        optimal.append(float(optimal_steps(env, config)))
    return targets, optimal


def run_seed(arm: str, seed: int, test_targets: int, budget: HerBudget,
             settings: dict[str, Any], known: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """One seed: train, then the first trials on its held-out targets (a generalize run)."""
    targets, optimal = held_out(arm, seed, test_targets, known)
    model, log, seconds = train(arm, seed, budget, settings)
    started = time.perf_counter()
    rows = first_trials(model, arm, seed, targets, optimal,
                        ExperimentConfig(env=arm).path_limit.initial)
    return {"seed": seed, "train_episodes": len(log), "train_steps": log.env_steps,
            "train_success": float(np.mean(log.reached)) if len(log) else None,
            "train_seconds": seconds, "eval_seconds": time.perf_counter() - started,
            "test": rows}


# -- the table -------------------------------------------------------------------------------

def percent(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f} %"


def ratio(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def table_row(label: str, s: dict[str, Any], budget: str, seconds: str) -> str:
    return (f"| {label} | {budget} | {percent(s['first_trial_success'])} | "
            f"{ratio(s['first_trial_steps_over_optimal'])} / "
            f"{ratio(s['first_trial_steps_over_optimal_median'])} | "
            f"{percent(s['first_trial_within_1_5_optimal'])} | {s['held_out_targets']} "
            f"({s['seeds']} seeds) | {seconds} |")


def markdown_table(results: Sequence[dict[str, Any]],
                   generalize: dict[str, Any] | None = None) -> str:
    """Our learners (a generalize JSON's summary, on the seeds the SAC runs used) and each
    SAC + HER result, one row each."""
    lines = ["| learner | training budget per seed | first trial reached | × shortest, mean "
             "/ median (reached ones) | within 1.5 × | held-out targets | s per seed "
             "(train + test) |", "|---|---|---|---|---|---|---|"]
    if generalize is not None:
        seeds = sorted({run["seed"] for result in results for run in result["runs"]})
        tests = results[0]["test_targets"] if results else None
        ours = [dict(run, test=run["test"][:tests]) for run in generalize["runs"]
                if run["seed"] in seeds]
        if ours:
            steps = [run["train_steps"] for run in ours if "train_steps" in run]
            ours_budget = f"{ours[0]['train_trials']} trials" + (
                f", {np.mean(steps):.0f} steps" if steps else "")
            lines.append(table_row("ours: field over (posture, target)",
                                   summarise(ours, "field"), ours_budget, "–"))
            lines.append(table_row("ours: per-target learner, from zero",
                                   summarise(ours, "per_target"), "none (from zero)", "–"))
            if all("coach_alone" in row for run in ours for row in run["test"]):
                lines.append(table_row("natural-posture coach alone",
                                       summarise(ours, "coach_alone"), "none", "–"))
    for result in results:
        runs = result["runs"]
        budget = result["budget"]
        spent = (f"{np.mean([r['train_episodes'] for r in runs]):.0f} episodes, "
                 f"{np.mean([r['train_steps'] for r in runs]):.0f} steps (cap "
                 f"{budget['episodes']} / {budget['env_steps']})")
        seconds = np.mean([r["train_seconds"] + r["eval_seconds"] for r in runs])
        lines.append(table_row(f"SAC + HER ({result['label']})", summarise(runs, LEARNER),
                               spent, f"{seconds:.0f}"))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", choices=sorted(GOAL_ENVS), default="armar3")
    parser.add_argument("--seed", type=int, default=0, help="the first seed")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--test-targets", type=int, default=10,
                        help="held-out targets per seed (generalize's --test-targets)")
    parser.add_argument("--episodes", type=int, default=HerBudget.episodes)
    parser.add_argument("--env-steps", type=int, default=HerBudget.env_steps)
    parser.add_argument("--time-limit", type=int, default=HerBudget.time_limit,
                        help="a training episode is truncated after this many steps")
    parser.add_argument("--set", action="append", default=[], metavar="sac.NAME=VALUE",
                        help="a SAC setting over SB3's defaults (repeatable)")
    parser.add_argument("--label", default="", help="this run's name in the table")
    parser.add_argument("--generalize", type=Path, default=None, metavar="GENERALIZE_JSON",
                        help="a reach-rl generalize result of the same env and seeds: its "
                        "shortest paths are used (its targets checked) and its rows tabled")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--table", type=Path, nargs="+", default=None, metavar="HER_JSON",
                        help="only print the table of earlier runs (needs no SB3)")
    args = parser.parse_args(argv)
    generalize = (json.loads(args.generalize.read_text(encoding="utf-8"))
                  if args.generalize is not None else None)
    if args.table is not None:
        results = [json.loads(p.read_text(encoding="utf-8")) for p in args.table]
        print(markdown_table(results, generalize))
        return
    versions = require_peers()
    settings = parse_settings(args.set)["sac"]
    budget = HerBudget(args.episodes, args.env_steps, args.time_limit)
    known = {run["seed"]: run for run in generalize["runs"]} if generalize else {}
    out = args.out or ROOT / "bench" / "peers" / "her" / f"{args.env.replace('-', '_')}.json"
    header = {"command": " ".join(["python -m bench.peers.run_her",
                                   *(sys.argv[1:] if argv is None else argv)]),
              "label": args.label or f"{budget.env_steps} steps", "env": GOAL_ENVS[args.env],
              "budget": asdict(budget), "test_targets": args.test_targets,
              "settings": settings, "her": HER_SETTINGS, "versions": versions,
              "cpus": os.cpu_count()}
    started = time.perf_counter()
    runs: list[dict[str, Any]] = []
    seeds = list(range(args.seed, args.seed + args.seeds))
    for seed in seeds:
        runs.append(run_seed(args.env, seed, args.test_targets, budget, settings, known))
        run = runs[-1]
        print(f"[{len(runs)}/{len(seeds)}] seed {seed}: {run['train_episodes']} episodes, "
              f"{run['train_steps']} steps, train success {percent(run['train_success'])}, "
              f"first trials {sum(r[LEARNER]['first_reached'] for r in run['test'])}/"
              f"{len(run['test'])}, {run['train_seconds']:.0f} + {run['eval_seconds']:.0f} s",
              flush=True)
        result = {**header, "complete": len(runs) == len(seeds), "seeds": seeds[:len(runs)],
                  "total_seconds": time.perf_counter() - started,
                  "summary": summarise(runs, LEARNER), "runs": runs}
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(markdown_table([result], generalize))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

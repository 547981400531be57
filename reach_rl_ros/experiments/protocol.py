"""The paper's protocol: N repeats of (train trials, then test trials), summarised honestly.

Repeat i of a condition is seeded with ``(seed, i)`` and owns its kernel layout and random
stream, so results do not depend on ``--jobs`` or on how repeats are grouped into batches.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from reach_rl_ros.config import UNITS_PER_TURN, BackendConfig, ExperimentConfig
from reach_rl_ros.envs import Arena2D, Armar3Arm, PaperArm
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.experiments.backends import ray_cpus, run_calls
from reach_rl_ros.learners.batch import LearnerBatch
from reach_rl_ros.learners.records import TrialRecords

SCHEMA = "reach_rl_ros.experiment/1"
GOOD_FACTOR = 1.5
"""A trial is "good" when it reaches the goal within this multiple of optimal_steps."""


def make_env(config: ExperimentConfig) -> Environment:
    if config.env == "paper-arm":
        return PaperArm(config.paper_arm)
    if config.env == "armar3":
        return Armar3Arm(config.armar3)
    if config.env == "arena2d":
        return Arena2D(config.arena)
    raise ValueError(f"unknown environment {config.env!r}")


def run_chunk(config: ExperimentConfig, repeats: list[int],
              trace_first: bool = False) -> dict[str, Any]:
    """Run some repeats of one condition in one lock-stepped batch (one process)."""
    env = make_env(config)
    p = config.protocol
    batch = LearnerBatch(env, [(p.seed, i) for i in repeats], config.kernels, config.action,
                         config.learning, config.reward, config.path_limit)
    learn = np.concatenate([np.ones(p.train_trials, dtype=bool),
                            np.full(p.test_trials, p.learn_during_test)])
    started = time.perf_counter()
    rec = batch.run(p.train_trials + p.test_trials, learn=learn,
                    trace_learner=0 if trace_first else None, engine=p.engine)
    seconds = time.perf_counter() - started
    return {"repeats": repeats, "records": rec, "seconds": seconds,
            "engine": batch.last_engine}


def _chunks(repeats: int, size: int) -> list[list[int]]:
    return [list(range(i, min(repeats, i + size))) for i in range(0, repeats, size)]


def run_condition(config: ExperimentConfig, jobs: int = 1, chunk_size: int | None = None,
                  progress: Callable[[int], None] | None = None,
                  trace_first: bool = False,
                  backend: BackendConfig | None = None) -> dict[str, Any]:
    """Run every repeat of a condition, on ``jobs`` processes (or ``backend``), and summarise.

    Repeats are stepped together in batches of ``chunk_size`` (default: an even split over the
    jobs, at most 50); the grouping and the backend change the speed, never the results.
    ``backend`` (default: a pool of ``jobs`` processes) may run the chunks as Ray tasks; its
    ``jobs`` then replaces ``jobs`` (0: one chunk per CPU of the Ray cluster).
    """
    shortest_path_for(config)  # an unreachable target is an error now, not after the run
    backend = BackendConfig(jobs=max(1, jobs)) if backend is None else backend
    jobs = backend.jobs
    if backend.kind == "ray" and jobs == 0:
        jobs = ray_cpus(backend)
    repeats = config.protocol.repeats
    if chunk_size is None:
        chunk_size = min(50, math.ceil(repeats / max(1, jobs)))
    chunks = _chunks(repeats, chunk_size)
    started = time.perf_counter()
    parts = run_calls(run_chunk, [(config, ch, trace_first and i == 0)
                                  for i, ch in enumerate(chunks)],
                      backend, progress, [len(ch) for ch in chunks])
    wall = time.perf_counter() - started
    records = merge_records([part["records"] for part in parts])
    paths = parts[0]["records"].paths if trace_first else {}
    result = {
        "schema": SCHEMA,
        "config": config.to_dict(),
        "runs": runs_as_json(records, config),
        "summary": summarise(records, config),
        "timing": {
            "wall_seconds": wall,
            "compute_seconds": sum(part["seconds"] for part in parts),
            "jobs": jobs,
            "backend": backend.kind,
            "steps": int(records.steps.sum()),
            "engines": sorted({part["engine"] for part in parts}),
        },
    }
    if paths:
        result["trace"] = {str(t): path.tolist() for t, path in paths.items()}
    return result


def merge_records(parts: list[TrialRecords]) -> TrialRecords:
    return TrialRecords(
        steps=np.concatenate([p.steps for p in parts]),
        reached=np.concatenate([p.reached for p in parts]),
        path_limit=np.concatenate([p.path_limit for p in parts]),
        returns=np.concatenate([p.returns for p in parts]),
        retries=np.concatenate([p.retries for p in parts]),
        learned=np.concatenate([p.learned for p in parts]),
    )


def runs_as_json(rec: TrialRecords, config: ExperimentConfig) -> list[dict[str, Any]]:
    p = config.protocol
    phases = ["train"] * p.train_trials + ["test"] * p.test_trials
    runs = []
    for i in range(rec.steps.shape[0]):
        runs.append({
            "repeat": i,
            "seed": [p.seed, i],
            "trials": [
                {"trial": t + 1, "phase": phases[t], "steps": int(rec.steps[i, t]),
                 "reached": bool(rec.reached[i, t]), "path_limit": int(rec.path_limit[i, t]),
                 "return": float(rec.returns[i, t])}
                for t in range(rec.steps.shape[1])
            ],
        })
    return runs


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"mean": math.nan, "sd": math.nan, "median": math.nan, "min": math.nan,
                "max": math.nan}
    return {"mean": float(values.mean()), "sd": float(values.std()),
            "median": float(np.median(values)), "min": float(values.min()),
            "max": float(values.max())}


_SHORTEST_CACHE: dict[str, Any] = {}


def shortest_path_for(config: ExperimentConfig) -> Any:
    """The nearest touching posture of the condition's task (cached per task)."""
    from reach_rl_ros.experiments.optimal import (
        nearest_touching_posture,
        nearest_touching_posture_joints,
    )

    task = {"armar3": config.armar3, "arena2d": config.arena}.get(config.env, config.paper_arm)
    key = repr((config.env, task))
    if key not in _SHORTEST_CACHE:
        env = make_env(config)
        if config.env == "arena2d":
            from reach_rl_ros.experiments.optimal import ShortestPath

            assert isinstance(env, Arena2D)  # the goal is a square: its nearest point
            _SHORTEST_CACHE[key] = ShortestPath(posture=env.nearest_goal_point(),
                                                distance=env.shortest_distance())
        elif config.env == "armar3":
            _SHORTEST_CACHE[key] = nearest_touching_posture_joints(env)
        else:
            _SHORTEST_CACHE[key] = nearest_touching_posture(env, env.target, env.radius)
    return _SHORTEST_CACHE[key]


def _first_trials(hits: np.ndarray) -> np.ndarray:
    """Per repeat, the first trial (1-based) where ``hits`` (repeats, trials) holds; else NaN."""
    first = np.argmax(hits, axis=1).astype(float) + 1.0
    first[~hits.any(axis=1)] = math.nan
    return first


def _median_of_finite(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else math.nan


def summarise(rec: TrialRecords, config: ExperimentConfig) -> dict[str, Any]:
    """The numbers the paper reports, plus what it leaves out (sd, medians, divergences)."""
    p = config.protocol
    train = slice(0, p.train_trials)
    test = slice(p.train_trials, p.train_trials + p.test_trials)
    test_steps, test_reached = rec.steps[:, test], rec.reached[:, test]
    success_steps = test_steps[test_reached]
    per_repeat_success = test_reached.mean(axis=1) if p.test_trials else np.zeros(0)
    per_repeat_steps = np.array([row[ok].mean() for row, ok in zip(test_steps, test_reached)
                                 if ok.any()])
    shortest = shortest_path_for(config)
    optimal = shortest.steps(config.action.step_length)
    test_mean = float(success_steps.mean()) if success_steps.size else math.nan
    first = _first_trials(rec.reached)
    good = _first_trials(rec.reached & (rec.steps <= GOOD_FACTOR * optimal))
    return {
        "repeats": int(rec.steps.shape[0]),
        "test_mean_steps": test_mean,
        "test_steps_sd": float(success_steps.std()) if success_steps.size else math.nan,
        "test_median_steps": float(np.median(success_steps)) if success_steps.size else math.nan,
        "test_mean_steps_all_trials": float(test_steps.mean()) if p.test_trials else math.nan,
        "test_success_rate": float(test_reached.mean()) if p.test_trials else math.nan,
        "test_success_rate_per_repeat": _stats(per_repeat_success),
        "test_mean_steps_per_repeat": _stats(per_repeat_steps),
        "train_success_rate": float(rec.reached[:, train].mean()) if p.train_trials else math.nan,
        "first_success_trial_median": _median_of_finite(first),
        "never_succeeded": int(np.sum(~np.isfinite(first))),
        "first_good_trial_median": _median_of_finite(good),
        "never_good": int(np.sum(~np.isfinite(good))),
        "diverged_repeats": int(np.sum(per_repeat_success < 0.5)),
        "optimal_steps": optimal,
        "steps_over_optimal": test_mean / optimal if optimal > 0 else math.nan,
        "shortest_path_units": shortest.distance,
    }


def swapped(config: ExperimentConfig) -> ExperimentConfig:
    """Start and goal exchanged, as the paper tried: the arm starts at the touching posture
    nearest to the old start, and the target is where the old start put the hand."""
    env = make_env(config)
    shortest = shortest_path_for(config)
    hand = [float(v) for v in env.hand(env.start[None])[0]]
    if config.env == "armar3":
        start_deg = [float(v) for v in config.armar3.to_degrees(shortest.posture)]
        return config.with_overrides({"armar3.start_deg": start_deg, "armar3.target": hand})
    start_deg = [float(v) * 360.0 / UNITS_PER_TURN for v in shortest.posture]
    return config.with_overrides({"paper_arm.start_deg": start_deg, "paper_arm.target": hand})


def add_oracle(result: dict[str, Any], config: ExperimentConfig) -> None:
    """Add the noisy straight-line oracle's numbers to a result's summary."""
    from reach_rl_ros.experiments.optimal import straight_line_oracle

    shortest = shortest_path_for(config)
    result["summary"]["oracle"] = straight_line_oracle(make_env(config), shortest.posture,
                                                      config.action)


def default_jobs() -> int:
    """The cores this process may use (at most 8); sched_getaffinity is Linux-only."""
    affinity = getattr(os, "sched_getaffinity", None)
    cores = len(affinity(0)) if affinity else (os.cpu_count() or 1)
    return max(1, min(cores, 8))

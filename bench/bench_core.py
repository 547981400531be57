"""Benchmarks of the learning core: per-step cost and whole-condition throughput.

Every figure is a ratio against a baseline measured in the same run (machines here are shared
and noisy):

* per decide+learn step, at 1 k, 10 k, 100 k kernels: the grid index against the brute-force
  index (every kernel tested on every step), for one learner and for a batch of 50;
* a whole 50-repeat condition (reward D, constraint punishment 35) on one process, with the
  numpy engine (lock-stepped batch) and the compiled engine (reach_rl_ros.learners.compiled, numba),
  against a straightforward per-step version (one learner at a time, brute-force lookup).
  The compiled engine is timed warm (after one call that loads or compiles it); that first
  call is reported on its own.

    python bench/bench_core.py            # full run, prints a table, writes bench/results.json
    python bench/bench_core.py --quick    # seconds; for checking that the benchmark still runs
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env, run_condition
from reach_rl_ros.learners.batch import LearnerBatch


def per_step(kernels: int, index: str, learners: int, steps: int,
             engine: str = "numpy") -> dict[str, Any]:
    """µs per learner-step of decide + learn, in random-walk trials that never reach the target
    (every step explores, visits new cells and learns; the worst case for the grid)."""
    config = ExperimentConfig().with_overrides({
        "kernels.count": kernels, "kernels.index": index,
        "paper_arm.target": [9.0, 9.0, 9.0],  # out of reach: each trial runs to its limit
        "path_limit.initial": steps, "path_limit.failure_increment": 0,
    })
    env = make_env(config)
    batch = LearnerBatch(env, [(1, i) for i in range(learners)], config.kernels, config.action,
                         config.learning, config.reward, config.path_limit)
    started = time.perf_counter()
    rec = batch.run(1, engine=engine)
    seconds = time.perf_counter() - started
    total = int(rec.steps.sum())
    return {"kernels": kernels, "index": index, "learners": learners, "steps": total,
            "engine": batch.last_engine, "seconds": seconds, "us_per_step": 1e6 * seconds / total}


def condition(repeats: int, index: str, chunk: int, jobs: int = 1,
              engine: str = "numpy") -> dict[str, Any]:
    config = ExperimentConfig().with_overrides({
        "reward.structure": "D", "reward.punishment_max": 35.0, "protocol.repeats": repeats,
        "kernels.index": index, "protocol.engine": engine})
    result = run_condition(config, jobs=jobs, chunk_size=chunk)
    t = result["timing"]
    return {"repeats": repeats, "index": index, "chunk": chunk, "jobs": jobs,
            "engine": ",".join(t["engines"]), "runs": result["runs"],
            "steps": t["steps"], "wall_seconds": t["wall_seconds"],
            "steps_per_second": t["steps"] / t["wall_seconds"],
            "test_mean_steps": result["summary"]["test_mean_steps"],
            "test_success_rate": result["summary"]["test_success_rate"]}


def _numba_version() -> str | None:
    try:
        import numba
    except ImportError:
        return None
    return numba.__version__


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(Path(__file__).with_name("results.json")))
    args = parser.parse_args()
    sizes = [1000, 10000] if args.quick else [1000, 10000, 100000]
    steps = 60 if args.quick else 400
    rows = []
    print(f"{'kernels':>8} {'learners':>8} {'grid µs/step':>13} {'brute µs/step':>14} "
          f"{'speed-up':>9} {'compiled µs/step':>17}")
    for kernels in sizes:
        for learners in (1, 50):
            brute_steps = steps if kernels * learners <= 1_000_000 else max(20, steps // 10)
            grid = per_step(kernels, "grid", learners, steps)
            brute = per_step(kernels, "brute_force", learners, brute_steps)
            ratio = brute["us_per_step"] / grid["us_per_step"]
            if not rows:
                per_step(kernels, "grid", 1, 2, engine="compiled")  # load (or compile) it
            fast = per_step(kernels, "grid", learners, steps, engine="compiled")
            rows.append({"grid": grid, "brute_force": brute, "speed_up": ratio,
                         "compiled": fast})
            print(f"{kernels:>8} {learners:>8} {grid['us_per_step']:>13.1f} "
                  f"{brute['us_per_step']:>14.1f} {ratio:>8.1f}× "
                  f"{fast['us_per_step']:>17.2f}", flush=True)
    repeats = 4 if args.quick else 50
    baseline_repeats = 2 if args.quick else 5
    started = time.perf_counter()
    condition(1, "grid", chunk=1, engine="compiled")  # a fresh process loads (or compiles) it
    first_call = time.perf_counter() - started
    fast = condition(repeats, "grid", chunk=repeats, engine="compiled")
    whole = condition(repeats, "grid", chunk=repeats)
    # The straightforward version: one learner at a time, every kernel tested every step.
    baseline = condition(baseline_repeats, "brute_force", chunk=1)
    identical = fast.pop("runs") == whole.pop("runs")
    baseline.pop("runs")
    ratio = whole["steps_per_second"] / baseline["steps_per_second"]
    fast_ratio = fast["steps_per_second"] / baseline["steps_per_second"]
    print(f"\n{repeats}-repeat D+35 condition, one process:")
    print(f"  numpy engine:    {whole['wall_seconds']:.2f} s, "
          f"{whole['steps_per_second']:.0f} steps/s  → {ratio:.1f}× the baseline")
    print(f"  compiled engine: {fast['wall_seconds']:.2f} s, "
          f"{fast['steps_per_second']:.0f} steps/s  → {fast_ratio:.1f}× the baseline, "
          f"{whole['wall_seconds'] / fast['wall_seconds']:.1f}× numpy; runs identical: "
          f"{identical}")
    print(f"  (the compiled engine's first call in this process, 1 repeat: {first_call:.2f} s)")
    print(f"baseline (one learner at a time, brute force, numpy, {baseline_repeats} repeats): "
          f"{baseline['steps_per_second']:.0f} steps/s")
    out = {
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine(),
                    "numba": _numba_version()},
        "per_step": rows,
        "condition": whole,
        "condition_compiled": fast,
        "compiled_first_call_seconds": first_call,
        "compiled_runs_identical": identical,
        "baseline": baseline,
        "condition_speed_up": ratio,
        "condition_compiled_speed_up": fast_ratio,
        "quick": args.quick,
    }
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

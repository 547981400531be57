"""The Ray backend against the process pool, and two local CPUs against one, in one run.

The workload is a sweep: the conditions of one of the paper's figures (default fig6cd, eight
conditions), each run by ``run_condition`` as ``reach-rl sweep`` runs it, on

* the pool with ``--jobs 1`` (in this process) and ``--jobs 2`` (a fresh pool of two worker
  processes per condition, as today);
* a local Ray instance of 1 CPU (one task per condition) and of 2 CPUs (two tasks per
  condition); Ray keeps its workers between conditions. Starting each instance is timed on
  its own and left out of the sweep's time; the sweep runs twice on it, with fresh workers
  (cold) and again (warm).

Every run must give the same runs as the first (checked). Reported as ratios measured side by
side: Ray's time over the pool's for the same CPUs (its overhead), and 1 CPU's time over 2's
(the speed-up), for the engine(s) asked for. This machine's two cores are shared, so repeat a
run before trusting a difference of a few per cent.

    python bench/bench_ray.py                      # ~3 min: numpy and compiled engines
    python bench/bench_ray.py --quick              # seconds: checks that the bench runs
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

from reach_rl_ros.config import BackendConfig, ExperimentConfig
from reach_rl_ros.experiments.backends import connect_ray, disconnect_ray
from reach_rl_ros.experiments.figures import figure_conditions
from reach_rl_ros.experiments.protocol import run_condition

SETUPS = [("pool", 1), ("pool", 2), ("ray", 1), ("ray", 2)]


def sweep(conditions: list[tuple[str, ExperimentConfig]], backend: BackendConfig
          ) -> tuple[float, list[Any]]:
    """Seconds for every condition on ``backend``, and the runs (to compare backends)."""
    started = time.perf_counter()
    runs = [run_condition(config, backend=backend)["runs"] for _, config in conditions]
    return time.perf_counter() - started, runs


def measure(conditions: list[tuple[str, ExperimentConfig]]) -> dict[str, Any]:
    """The four setups on one workload; the ratios between them.

    This process is warmed first (the shortest paths are cached and the compiled engine is
    loaded, which forked pool workers inherit). A Ray instance's workers are fresh
    processes that import the package on their first task, so Ray runs the sweep twice:
    ``cold`` (the first sweep after starting) and ``warm`` (the same workers again).
    """
    for _, config in conditions:  # warm-up: shortest paths, engine loading
        run_condition(config.with_overrides({"protocol.repeats": 1}))
    seconds: dict[str, float] = {}
    startup: dict[str, float] = {}
    reference = None
    for kind, cpus in SETUPS:
        backend = BackendConfig(kind=kind, jobs=cpus)
        passes = ["cold", "warm"] if kind == "ray" else [""]
        if kind == "ray":
            started = time.perf_counter()
            connect_ray(backend)  # a local instance of `cpus` CPUs
            startup[f"ray{cpus}"] = time.perf_counter() - started
        try:
            for label in passes:
                took, runs = sweep(conditions, backend)
                if reference is None:
                    reference = runs
                elif runs != reference:
                    raise AssertionError(f"{kind} with {cpus} CPUs gave other runs than pool 1")
                seconds[f"{kind}{cpus}{'_' + label if label else ''}"] = took
        finally:
            if kind == "ray":
                disconnect_ray()
    ratios = {}
    for label in ("cold", "warm"):
        ratios[f"ray_over_pool_1cpu_{label}"] = seconds[f"ray1_{label}"] / seconds["pool1"]
        ratios[f"ray_over_pool_2cpus_{label}"] = seconds[f"ray2_{label}"] / seconds["pool2"]
        ratios[f"speedup_2cpus_ray_{label}"] = seconds[f"ray1_{label}"] / seconds[f"ray2_{label}"]
    ratios["speedup_2cpus_pool"] = seconds["pool1"] / seconds["pool2"]
    return {"seconds": seconds, "ray_startup_seconds": startup, **ratios,
            "runs_identical": True}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--figure", default="fig6cd")
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--engines", default="numpy,compiled")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(Path(__file__).with_name("ray.json")))
    args = parser.parse_args()
    base = ExperimentConfig().with_overrides({"protocol.repeats": args.repeats})
    if args.quick:
        base = base.with_overrides({"protocol.repeats": 4, "protocol.train_trials": 3,
                                    "protocol.test_trials": 2, "kernels.count": 2000})
    results: dict[str, Any] = {
        "quick": args.quick, "figure": args.figure, "repeats": base.protocol.repeats,
        "machine": {"cpus": len(os.sched_getaffinity(0)), "python": platform.python_version(),
                    "load_before": os.getloadavg()[0]},
        "engines": {}}
    for engine in args.engines.split(","):
        conditions = figure_conditions(args.figure, base.with_overrides(
            {"protocol.engine": engine}))
        if args.quick:
            conditions = conditions[:2]
        row = measure(conditions)
        results["engines"][engine] = row
        s = row["seconds"]
        print(f"{engine}: {len(conditions)} conditions × {base.protocol.repeats} repeats; "
              f"pool 1 {s['pool1']:.2f} s, pool 2 {s['pool2']:.2f} s; ray 1 "
              f"{s['ray1_cold']:.2f} s cold / {s['ray1_warm']:.2f} s warm, ray 2 "
              f"{s['ray2_cold']:.2f} / {s['ray2_warm']:.2f} s (starting ray: "
              f"{row['ray_startup_seconds']['ray1']:.1f} / {row['ray_startup_seconds']['ray2']:.1f}"
              f" s, not included)")
        for label in ("cold", "warm"):
            print(f"  {label}: ray / pool {row[f'ray_over_pool_1cpu_{label}']:.2f} (1 CPU), "
                  f"{row[f'ray_over_pool_2cpus_{label}']:.2f} (2 CPUs); 2 CPUs against 1: ray "
                  f"{row[f'speedup_2cpus_ray_{label}']:.2f} ×, pool "
                  f"{row['speedup_2cpus_pool']:.2f} ×")
    results["machine"]["load_after"] = os.getloadavg()[0]
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Benchmark of the field over (posture, target): its cost from 10 k to 1 M kernels in 7-D.

For one target the field is a posture layout of the kernels that reach it (its slice), so a
step costs what a step of a posture field of the slice's size costs, whatever the whole
field's count. Measured per field size, in one run, against the paper's per-target learner
(10 000 kernels in 4-D) as the baseline:

* making the slice for a new target (once per target);
* lookup and update per step (the grid index's active set, Q of the state, eq. 5's write),
  on a random walk of the report's step length through the slice (new cells all the way);
* a whole agent step (propose, retry, measure, learn), on the paper arm with a target out of
  reach, so that every trial walks to its limit.

The field's kernel diameters shrink as the count grows (∝ count^(−1/7), 4000–7000 units at
100 000) so that about as many kernels are active at a state: a larger field is a finer one.

    python bench/bench_target_field.py          # 10 k – 1 M, writes bench/target_field.json
    python bench/bench_target_field.py --quick  # seconds; for checking that it still runs
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import ExperimentConfig, KernelConfig
from reach_rl_ros.core.kernels import slice_layout
from reach_rl_ros.core.learning import increase_columns
from reach_rl_ros.experiments.generalize import aim
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.target_field import TargetBox, TargetField

REFERENCE_COUNT = 100_000
REFERENCE_DIAMETERS = (4000.0, 7000.0)
BOX = TargetBox(np.full(3, -2.0), np.full(3, 2.0))  # the paper arm's reach
TARGET = np.array([0.3, 1.2, 0.9])  # the paper's goal
OUT_OF_REACH = np.array([9.0, 9.0, 9.0])


def field_kernels(count: int) -> KernelConfig:
    scale = (REFERENCE_COUNT / count) ** (1.0 / 7.0)
    low, high = REFERENCE_DIAMETERS
    return KernelConfig(count=count, diameter_min=low * scale, diameter_max=high * scale)


def lookup_and_update(agent: ReachingAgent, steps: int, rng: np.random.Generator
                      ) -> dict[str, float]:
    """µs per step of the active set, Q(s) and the eq. 5 write along a random walk: the first
    time through (each cell's candidate list filled on its first visit) and again along the
    same walk (filled cells, as in a trial over known ground)."""
    index, q_field = agent.index, agent.q
    directions = rng.normal(size=(steps, 4))
    directions *= 400.0 / np.linalg.norm(directions, axis=1, keepdims=True)
    walk = np.clip(5000.0 + np.cumsum(directions, axis=0), 0.0, 10000.0)
    learner = np.array([0])
    columns = increase_columns(4)[None, :]
    timings, active_counts = [], []
    for _ in range(2):
        started = time.perf_counter()
        for state in walk:
            active = index.active(learner, state[None])
            q = q_field.q_values_flat(active)
            q_field.update(active, columns, q[:, 0::2] + 0.1, 0.97, None, None)
            active_counts.append(int(active.counts[0]))
        timings.append(1e6 * (time.perf_counter() - started) / steps)
    q_field.commit(0)
    return {"us_per_step": timings[0], "us_per_step_warm": timings[1],
            "active_mean": float(np.mean(active_counts))}


def agent_steps(agent: ReachingAgent, steps: int) -> float:
    """µs per whole agent step on the paper arm, a target out of reach (one trial)."""
    config = ExperimentConfig()
    env = make_env(config)
    aim(env, OUT_OF_REACH)
    started = time.perf_counter()
    result = run_trials(agent, env, 1)[0]
    return 1e6 * (time.perf_counter() - started) / result.steps


def learner_settings(steps: int) -> dict[str, Any]:
    config = ExperimentConfig().with_overrides({"path_limit.initial": steps,
                                                "path_limit.failure_increment": 0})
    env = make_env(config)
    return {"action": config.action, "learning": config.learning, "reward": config.reward,
            "path_limit": config.path_limit, "low": env.low, "high": env.high,
            "touch_distance": env.radius}


def measure(counts: list[int], steps: int) -> dict[str, Any]:
    settings = learner_settings(steps)
    config = ExperimentConfig()
    baseline = ReachingAgent((1, 0), 4, config.kernels, **settings)
    base_lookup = lookup_and_update(baseline, steps, np.random.default_rng(0))
    base_agent = agent_steps(ReachingAgent((1, 0), 4, config.kernels, **settings), steps)
    rows = []
    for count in counts:
        kernels = field_kernels(count)
        started = time.perf_counter()
        field = TargetField(kernels, 4, BOX, np.random.default_rng(1))
        built = time.perf_counter() - started
        units = BOX.to_units(TARGET, kernels.space_size)
        started = time.perf_counter()
        for _ in range(5):
            slice_layout(field.layout, units)
        sliced_s = (time.perf_counter() - started) / 5
        started = time.perf_counter()
        sliced = field.agent_for(TARGET, (1, 0), **settings)
        agent_s = time.perf_counter() - started
        lookup = lookup_and_update(sliced.agent, steps, np.random.default_rng(0))
        whole = agent_steps(field.agent_for(TARGET, (1, 0), **settings).agent, steps)
        rows.append({
            "kernels": count, "diameters": [kernels.diameter_min, kernels.diameter_max],
            "slice_kernels": int(sliced.ids.size), "memory_bytes": field.memory_bytes,
            "build_s": built, "slice_ms": 1e3 * sliced_s, "new_target_agent_ms": 1e3 * agent_s,
            "lookup_update_us": lookup["us_per_step"], "active_mean": lookup["active_mean"],
            "lookup_update_vs_baseline": lookup["us_per_step"] / base_lookup["us_per_step"],
            "lookup_update_warm_us": lookup["us_per_step_warm"],
            "lookup_update_warm_vs_baseline":
                lookup["us_per_step_warm"] / base_lookup["us_per_step_warm"],
            "agent_step_us": whole, "agent_step_vs_baseline": whole / base_agent})
        print(f"{count:>9} kernels: slice {sliced.ids.size:>6} kernels in "
              f"{1e3 * sliced_s:6.1f} ms, lookup+update {lookup['us_per_step']:6.1f} µs "
              f"(warm {lookup['us_per_step_warm']:5.1f}) "
              f"({lookup['active_mean']:.0f} active; {rows[-1]['lookup_update_vs_baseline']:.2f}"
              f" x baseline), agent step {whole:6.0f} µs "
              f"({rows[-1]['agent_step_vs_baseline']:.2f} x)", flush=True)
    return {"baseline": {"kernels": config.kernels.count, "dims": 4,
                         "lookup_update_us": base_lookup["us_per_step"],
                         "lookup_update_warm_us": base_lookup["us_per_step_warm"],
                         "active_mean": base_lookup["active_mean"],
                         "agent_step_us": base_agent},
            "field": rows, "steps": steps, "python": platform.python_version(),
            "numpy": np.__version__, "date": time.strftime("%Y-%m-%d")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", help="JSON file (default: bench/target_field.json for a full "
                                      "run, none for --quick)")
    args = parser.parse_args()
    if args.quick:
        result = {**measure([10_000, 30_000], 200), "quick": True}
    else:
        result = {**measure([10_000, 30_000, 100_000, 300_000, 1_000_000], 3000),
                  "quick": False}
    out = args.out or (None if args.quick else str(Path(__file__).with_name("target_field.json")))
    if out:
        Path(out).write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {out}")
    base = result["baseline"]
    print(f"baseline (the paper's learner, {base['kernels']} kernels in 4-D): lookup+update "
          f"{base['lookup_update_us']:.1f} µs, warm {base['lookup_update_warm_us']:.1f} µs "
          f"({base['active_mean']:.0f} active), agent step {base['agent_step_us']:.0f} µs")


if __name__ == "__main__":
    main()

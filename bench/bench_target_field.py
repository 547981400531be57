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

The lookup and update and the whole agent step are measured on both engines of the agent's
index and Q field (``ReachingAgent(engine=...)``): numpy, and compiled (numba; skipped, and
reported as such, where numba is missing). The issue's goal is ≤ 50 µs a lookup and update at
≥ 100 000 kernels in 7-D; the JSON says whether this run met it, on which engine, and the
growth of the cost from the smallest field to the largest.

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
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import ExperimentConfig, KernelConfig
from reach_rl_ros.core.kernels import slice_layout
from reach_rl_ros.core.learning import increase_columns
from reach_rl_ros.experiments.generalize import aim
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, agent_engine, run_trials
from reach_rl_ros.learners.target_field import TargetBox, TargetField

REFERENCE_COUNT = 100_000
REFERENCE_DIAMETERS = (4000.0, 7000.0)
BOX = TargetBox(np.full(3, -2.0), np.full(3, 2.0))  # the paper arm's reach
TARGET = np.array([0.3, 1.2, 0.9])  # the paper's goal
OUT_OF_REACH = np.array([9.0, 9.0, 9.0])
GOAL_US = 50.0
GOAL_KERNELS = 100_000
"""Issue 17: ≤ 50 µs a lookup and update with ≥ 100 000 kernels in 7-D."""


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


def compiled_available() -> bool:
    """Whether the agent's compiled engine runs here (numba installed and recent enough)."""
    probe = ReachingAgent((0, 0), 4, KernelConfig(count=10), **learner_settings(1))
    return agent_engine("auto", probe.layout, probe.kernels) == "compiled"


def measure(counts: list[int], steps: int) -> dict[str, Any]:
    settings = learner_settings(steps)
    config = ExperimentConfig()
    engines = ["numpy", "compiled"] if compiled_available() else ["numpy"]
    if "compiled" in engines:  # numba's cached machine code loaded before any timing
        lookup_and_update(ReachingAgent((1, 0), 4, config.kernels, **settings,
                                        engine="compiled"), 50, np.random.default_rng(0))
    base: dict[str, dict[str, float]] = {}
    for engine in engines:
        baseline = ReachingAgent((1, 0), 4, config.kernels, **settings, engine=engine)
        base[engine] = lookup_and_update(baseline, steps, np.random.default_rng(0))
        base[engine]["agent_step_us"] = agent_steps(
            ReachingAgent((1, 0), 4, config.kernels, **settings, engine=engine), steps)
    reference = base["numpy"]  # the paper's learner on numpy: every ratio's denominator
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
        row: dict[str, Any] = {
            "kernels": count, "diameters": [kernels.diameter_min, kernels.diameter_max],
            "slice_kernels": int(sliced.ids.size), "memory_bytes": field.memory_bytes,
            "build_s": built, "slice_ms": 1e3 * sliced_s, "new_target_agent_ms": 1e3 * agent_s}
        for engine in engines:
            agent = (sliced.agent if engine == "numpy"
                     else field.agent_for(TARGET, (1, 0), **settings, engine=engine).agent)
            lookup = lookup_and_update(agent, steps, np.random.default_rng(0))
            whole = agent_steps(field.agent_for(TARGET, (1, 0), **settings,
                                                engine=engine).agent, steps)
            key = "" if engine == "numpy" else "_compiled"
            row.update({
                f"lookup_update{key}_us": lookup["us_per_step"],
                f"lookup_update{key}_vs_baseline":
                    lookup["us_per_step"] / reference["us_per_step"],
                f"lookup_update{key}_warm_us": lookup["us_per_step_warm"],
                f"lookup_update{key}_warm_vs_baseline":
                    lookup["us_per_step_warm"] / reference["us_per_step_warm"],
                f"agent_step{key}_us": whole,
                f"agent_step{key}_vs_baseline": whole / reference["agent_step_us"]})
            if engine == "numpy":
                row["active_mean"] = lookup["active_mean"]
        if "compiled" in engines:
            row["compiled_vs_numpy"] = row["lookup_update_compiled_us"] / row["lookup_update_us"]
            row["compiled_warm_vs_numpy"] = (row["lookup_update_compiled_warm_us"]
                                             / row["lookup_update_warm_us"])
            row["agent_step_compiled_vs_numpy"] = (row["agent_step_compiled_us"]
                                                   / row["agent_step_us"])
        rows.append(row)
        line = (f"{count:>9} kernels: slice {sliced.ids.size:>6} kernels in "
                f"{1e3 * sliced_s:6.1f} ms ({row['active_mean']:.0f} active); lookup+update "
                f"numpy {row['lookup_update_us']:6.1f} µs (warm "
                f"{row['lookup_update_warm_us']:5.1f}, {row['lookup_update_vs_baseline']:.2f} x "
                f"baseline)")
        if "compiled" in engines:
            line += (f", compiled {row['lookup_update_compiled_us']:5.1f} µs (warm "
                     f"{row['lookup_update_compiled_warm_us']:5.1f}, "
                     f"{row['compiled_vs_numpy']:.3f} x numpy)")
        line += f"; agent step numpy {row['agent_step_us']:4.0f} µs"
        if "compiled" in engines:
            line += f", compiled {row['agent_step_compiled_us']:4.0f} µs"
        print(line, flush=True)
    return {"baseline": {"kernels": config.kernels.count, "dims": 4,
                         "lookup_update_us": reference["us_per_step"],
                         "lookup_update_warm_us": reference["us_per_step_warm"],
                         "active_mean": reference["active_mean"],
                         "agent_step_us": reference["agent_step_us"],
                         **({"lookup_update_compiled_us": base["compiled"]["us_per_step"],
                             "lookup_update_compiled_warm_us":
                                 base["compiled"]["us_per_step_warm"],
                             "agent_step_compiled_us": base["compiled"]["agent_step_us"]}
                            if "compiled" in engines else {})},
            "field": rows, "engines": engines, "goal": goal(rows, engines), "steps": steps,
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba_version(), "date": time.strftime("%Y-%m-%d")}


def goal(rows: list[dict[str, Any]], engines: list[str]) -> dict[str, Any]:
    """Issue 17 measured: the first walk (cells filled on the way) at every size from
    GOAL_KERNELS up must cost ≤ GOAL_US; the growth is largest size's cost / smallest's."""
    result: dict[str, Any] = {"us": GOAL_US, "min_kernels": GOAL_KERNELS}
    for engine in engines:
        key = "lookup_update_us" if engine == "numpy" else "lookup_update_compiled_us"
        large = [row[key] for row in rows if row["kernels"] >= GOAL_KERNELS]
        result[engine] = {
            "met": bool(large) and max(large) <= GOAL_US,
            "worst_us_at_or_above_min": max(large) if large else None,
            "growth": rows[-1][key] / rows[0][key],
            "growth_warm": rows[-1][key.replace("_us", "_warm_us")]
                           / rows[0][key.replace("_us", "_warm_us")],
            "growth_span": [rows[0]["kernels"], rows[-1]["kernels"]]}
    return result


def numba_version() -> str | None:
    """Read from the install's metadata: only learners/compiled.py imports numba."""
    try:
        return metadata.version("numba")
    except metadata.PackageNotFoundError:
        return None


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
    print(f"baseline (the paper's learner, {base['kernels']} kernels in 4-D, numpy): "
          f"lookup+update {base['lookup_update_us']:.1f} µs, warm "
          f"{base['lookup_update_warm_us']:.1f} µs ({base['active_mean']:.0f} active), agent "
          f"step {base['agent_step_us']:.0f} µs")
    for engine in result["engines"]:
        g = result["goal"][engine]
        print(f"goal ≤ {GOAL_US:.0f} µs at ≥ {GOAL_KERNELS} kernels, {engine}: "
              f"{'met' if g['met'] else 'NOT met'} (worst {g['worst_us_at_or_above_min']} µs); "
              f"growth {g['growth_span'][0]} -> {g['growth_span'][1]} kernels: "
              f"x {g['growth']:.2f} (warm x {g['growth_warm']:.2f})")


if __name__ == "__main__":
    main()

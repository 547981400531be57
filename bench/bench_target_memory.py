"""Memory per target of the learner's agent: traced allocations and RSS around creating targets.

    PYTHONPATH=. python bench/bench_target_memory.py --targets 1000 --max-targets 64

Creates ``--targets`` targets one after the other (each with non-zero weights, as after
learning) in a ReachingAgent with the learner node's kernels, once with every target kept in
memory (no limit) and once with ``--max-targets`` (the rest evicted to a temporary folder),
and prints JSON: bytes per target and per 1,000 targets (tracemalloc), the RSS growth, and the
time a target switch takes with eviction.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.learners.agent import ReachingAgent


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize()


def measure(targets: int, max_targets: int | None, folder: Path | None) -> dict[str, float]:
    cfg = LearnerNodeConfig()
    agent = ReachingAgent(cfg.seed, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                          cfg.path_limit, max_targets=max_targets, weights_dir=folder)
    shape = agent.weights().shape
    rss0 = _rss_bytes()
    tracemalloc.start()
    base, _ = tracemalloc.get_traced_memory()
    started = time.perf_counter()
    for i in range(targets):
        agent.switch_target(f"t{i}")
        agent.q.set_learner_weights(0, np.full(shape, 1.0 + i))
    elapsed = time.perf_counter() - started
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    grown = current - base
    evicted = targets + 1 - agent.targets_in_memory
    return {"targets": targets, "max_targets": max_targets or 0,
            "in_memory": agent.targets_in_memory,
            "traced_bytes": grown, "traced_bytes_per_target": grown / targets,
            "traced_mb_per_1000_targets": grown / targets * 1000 / 1e6,
            "traced_peak_mb": (peak - base) / 1e6,
            "rss_growth_mb": (_rss_bytes() - rss0) / 1e6,
            "weights_bytes_per_target": int(np.prod(shape)) * 8,
            # the first target's weights were there before tracing began
            "bytes_per_evicted_target": (
                (grown - (agent.targets_in_memory - 1) * int(np.prod(shape)) * 8) / evicted
                if evicted else None),
            "switch_ms": elapsed / targets * 1e3}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=1000)
    parser.add_argument("--max-targets", type=int, default=64)
    args = parser.parse_args(argv)
    unbounded = measure(args.targets, None, None)
    with tempfile.TemporaryDirectory() as tmp:
        bounded = measure(args.targets, args.max_targets, Path(tmp))
    json.dump({"unbounded": unbounded, "bounded": bounded}, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())

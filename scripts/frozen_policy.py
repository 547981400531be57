"""The kernel learner in Gymnasium: its frozen policy against the learner learning on.

After ``--train`` learning episodes on reach_rl_ros/PaperArm-v0 (the env's own noise), each
seed's learner runs ``--test`` episodes frozen (learn=False: what ``predict`` gives) and, from
the same weights, ``--test`` episodes learning on (the paper's test phase). Prints both.

    PYTHONPATH=. .venv/bin/python scripts/frozen_policy.py --seeds 10
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium
import numpy as np

import reach_rl_ros  # noqa: F401  (registers the ids)
from reach_rl_ros.gym.agent import KernelAgent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--train", type=int, default=20)
    parser.add_argument("--test", type=int, default=20)
    args = parser.parse_args()
    env = gymnasium.make("reach_rl_ros/PaperArm-v0")
    rows: dict[str, list[tuple[bool, int]]] = {"frozen": [], "learning on": []}
    with tempfile.TemporaryDirectory() as folder:
        for seed in range(args.seeds):
            agent = KernelAgent(env, seed=seed)
            agent.learn(env, args.train, seed=1000 + seed)
            weights = Path(folder) / f"{seed}.npz"
            agent.save(weights)
            for label, learn in (("frozen", False), ("learning on", True)):
                trained = KernelAgent(env, seed=seed)
                trained.load(weights)
                results = trained.learn(env, args.test, seed=2000 + seed,
                                        learn=np.full(args.test, learn))
                rows[label] += [(r.reached, r.steps) for r in results]
    for label, results in rows.items():
        reached = np.array([ok for ok, _ in results])
        steps = np.array([n for ok, n in results if ok])
        print(f"{label:12s} success {100 * reached.mean():.1f} % of {reached.size} episodes, "
              f"steps of successes {steps.mean():.1f} (median {np.median(steps):.0f})")


if __name__ == "__main__":
    main()

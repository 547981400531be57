"""How often Δ (eq. 2) is exactly zero, in all or some components, at a learning rate μ.

The numbers behind docs/RESULTS.md, "Seeds, step length and μ": eq. 3 turns any non-zero Δ into a
full step, so exact zeros (the random fallback direction, or no movement of an angle) are
the only way the policy leaves a stale sign pattern. Runs the numpy engine, whose eq. 2–3
function it wraps to count.

    .venv/bin/python scripts/zero_delta_share.py --repeats 10 0.999999 1.0
"""

from __future__ import annotations

import argparse

import numpy as np

from reach_rl_ros.config import ExperimentConfig
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners import batch as session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("learning_rates", nargs="+", type=float)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    counts = {"steps": 0, "all_zero": 0, "some_zero": 0}
    original = session.normalised_steps

    def counting(deltas, step_length, fallback, active_counts):
        steps, explore = original(deltas, step_length, fallback, active_counts)
        counts["steps"] += len(deltas)
        counts["all_zero"] += int(np.count_nonzero(explore))
        counts["some_zero"] += int(np.count_nonzero((deltas == 0).any(axis=1) & ~explore))
        return steps, explore

    session.normalised_steps = counting
    for rate in args.learning_rates:
        counts.update(steps=0, all_zero=0, some_zero=0)
        config = ExperimentConfig().with_overrides({"learning.learning_rate": rate})
        p = config.protocol
        batch = session.LearnerBatch(make_env(config), [(p.seed, i) for i in range(args.repeats)],
                                     config.kernels, config.action, config.learning,
                                     config.reward, config.path_limit)
        rec = batch.run(p.train_trials + p.test_trials, engine="numpy")
        test_steps = rec.steps[:, p.train_trials:][rec.reached[:, p.train_trials:]]
        print(f"μ = {rate}: {counts['steps']} steps, Δ all zero in "
              f"{counts['all_zero'] / counts['steps']:.1%}, some component zero in "
              f"{counts['some_zero'] / counts['steps']:.1%}; test steps {test_steps.mean():.1f}")


if __name__ == "__main__":
    main()

"""How often a condition's successful test trials hit the constraint borders (random retries),
in its short and its long trials: is the long tail a border effect?

The per-trial result files do not keep the retries, so this re-runs the condition (same seeds,
same runs) in one process; extra ``--set`` options as for reach-rl.

    .venv/bin/python scripts/border_retries.py --set reward.punishment_max=0
"""

from __future__ import annotations

import argparse

import numpy as np

from reach_rl_ros.cli import config_from_args
from reach_rl_ros.experiments.protocol import run_chunk


def border_retries(steps: np.ndarray, retries: np.ndarray, reached: np.ndarray, long: int
                   ) -> dict[str, float]:
    """Retries per step and the share of trials with a retry, in successful trials of at most
    and of more than ``long`` steps."""
    out: dict[str, float] = {}
    for name, rows in (("short", reached & (steps <= long)), ("long", reached & (steps > long))):
        out[f"{name}_trials"] = float(rows.sum())
        out[f"{name}_retries_per_step"] = float(retries[rows].sum() / max(1, steps[rows].sum()))
        out[f"{name}_with_retry"] = float((retries[rows] > 0).mean()) if rows.any() else 0.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--long", type=int, default=20)
    args = parser.parse_args()
    ns = argparse.Namespace(config=None, env=None, reward=None, punishment=None,
                            train_trials=None, test_trials=None, repeats=None, seed=None,
                            goal=None, start=None, swap=False, set=args.set)
    config = config_from_args(ns)
    p = config.protocol
    rec = run_chunk(config, list(range(p.repeats)))["records"]
    test = slice(p.train_trials, p.train_trials + p.test_trials)
    v = border_retries(rec.steps[:, test], rec.retries[:, test], rec.reached[:, test],
                       args.long)
    print(f"{' '.join(args.set) or 'default'}: successful test trials ≤ {args.long} steps: "
          f"{v['short_trials']:.0f}, {v['short_retries_per_step']:.3f} retries per step, "
          f"{100 * v['short_with_retry']:.0f} % with a retry; > {args.long} steps: "
          f"{v['long_trials']:.0f}, {v['long_retries_per_step']:.3f} per step, "
          f"{100 * v['long_with_retry']:.0f} % with a retry")


if __name__ == "__main__":
    main()

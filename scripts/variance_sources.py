"""Where a condition's sd of test steps comes from: every way of measuring it, side by side.

The paper says constraint punishment "drastically" reduces the variance (Fig. 6 C/D) but not
over what. This prints, for each per-condition result file: the sd over all successful test
trials (what our tables give), the sd of the per-repeat means (the spread between learners),
the median of the per-repeat sds (the spread within a typical learner), the sd over trials
without the repeats holding the most steps, and the share of the trial variance that the
trials longer than ``--long`` steps make.

    .venv/bin/python scripts/variance_sources.py results/sweeps/claims_variance_mu1/*.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from worst_repeat import successful_test_steps


def variance_sources(per_repeat: list[list[int]], drop: int = 1, long: int = 20
                     ) -> dict[str, float]:
    """The sds and shares above, for per-repeat lists of successful test-trial steps."""
    kept = [np.asarray(s, dtype=float) for s in per_repeat if len(s)]
    every = np.concatenate(kept)
    means = np.array([s.mean() for s in kept])
    worst = set(np.argsort([-s.sum() for s in kept])[:drop].tolist())
    rest = np.concatenate([s for i, s in enumerate(kept) if i not in worst])
    squares = (every - every.mean()) ** 2
    return {"mean": float(every.mean()), "sd_trials": float(every.std()),
            "sd_repeat_means": float(means.std()),
            "median_sd_within": float(np.median([s.std() for s in kept])),
            "sd_trials_without_worst": float(rest.std()),
            "long_trials_pct": float(100 * np.mean(every > long)),
            "long_share_of_variance_pct": float(100 * squares[every > long].sum()
                                                / squares.sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("conditions", nargs="+", type=Path,
                        help="per-condition result files (results/sweeps/<name>/<label>.json)")
    parser.add_argument("--drop", type=int, default=1,
                        help="how many repeats (most steps first) to leave out (default 1)")
    parser.add_argument("--long", type=int, default=20, help="a long trial: more steps")
    args = parser.parse_args()
    print("| condition | mean | sd over trials | sd of repeat means | median sd within a "
          f"repeat | sd over trials without the {args.drop} worst | trials > {args.long} "
          f"steps | their share of the variance |")
    print("|---|---|---|---|---|---|---|---|")
    for path in args.conditions:
        v = variance_sources(successful_test_steps(json.loads(path.read_text())), args.drop,
                             args.long)
        print(f"| {path.parent.name}/{path.stem} | {v['mean']:.1f} | {v['sd_trials']:.1f} | "
              f"{v['sd_repeat_means']:.1f} | {v['median_sd_within']:.1f} | "
              f"{v['sd_trials_without_worst']:.1f} | {v['long_trials_pct']:.1f} % | "
              f"{v['long_share_of_variance_pct']:.0f} % |")


if __name__ == "__main__":
    main()

"""How much of a condition's mean test steps one stuck learner makes: the mean over successful
test trials with and without the repeat that took the most of those steps.

The paper's mean counts every successful trial, so a single learner that wanders for hundreds
of steps per trial can move a 50-repeat mean by several steps; this says whether it did.

    .venv/bin/python scripts/worst_repeat.py results/sweeps/faithful_heldout/*seed=6.json

With ``--long N`` it also says how the long trials (more than N steps) are spread: their share
of the successful test trials and of their steps, how many repeats have one, and the mean
without them, which tells one stuck learner from a tail that every repeat shares.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def successful_test_steps(result: dict) -> list[list[int]]:
    """Per repeat, the steps of its test trials that reached the target."""
    return [[t["steps"] for t in run["trials"] if t["phase"] == "test" and t["reached"]]
            for run in result["runs"]]


def describe(path: Path) -> str:
    per_repeat = successful_test_steps(json.loads(path.read_text()))
    totals = [sum(steps) for steps in per_repeat]
    worst = int(np.argmax(totals))
    every = [s for steps in per_repeat for s in steps]
    others = [s for i, steps in enumerate(per_repeat) if i != worst for s in steps]
    return (f"{path.name}: mean {np.mean(every):.1f} steps; repeat {worst} took "
            f"{100 * totals[worst] / sum(totals):.0f} % of the steps "
            f"(mean {np.mean(per_repeat[worst]):.0f}); without it {np.mean(others):.1f}")


def describe_long(path: Path, longer_than: int) -> str:
    """The successful test trials longer than ``longer_than`` steps: how many, how much of
    the steps they take, in how many repeats, and the mean of the others."""
    per_repeat = successful_test_steps(json.loads(path.read_text()))
    every = np.array([s for steps in per_repeat for s in steps])
    long = every > longer_than
    repeats = sum(1 for steps in per_repeat if max(steps, default=0) > longer_than)
    return (f"{path.name}: trials over {longer_than} steps: {100 * long.mean():.1f} % of the "
            f"successful test trials, {100 * every[long].sum() / every.sum():.0f} % of their "
            f"steps, in {repeats} of {len(per_repeat)} repeats; median {np.median(every):.0f}; "
            f"mean without them {every[~long].mean():.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("conditions", nargs="+", type=Path,
                        help="per-condition result files (results/sweeps/<name>/<label>.json)")
    parser.add_argument("--long", type=int, default=None, metavar="N",
                        help="also describe the successful test trials longer than N steps")
    args = parser.parse_args()
    for path in args.conditions:
        print(describe(path))
        if args.long is not None:
            print(describe_long(path, args.long))


if __name__ == "__main__":
    main()

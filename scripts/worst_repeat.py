"""How much of a condition's mean test steps one stuck learner makes: the mean over successful
test trials with and without the repeat that took the most of those steps.

The paper's mean counts every successful trial, so a single learner that wanders for hundreds
of steps per trial can move a 50-repeat mean by several steps; this says whether it did.

    .venv/bin/python scripts/worst_repeat.py results/sweeps/faithful_heldout/*seed=6.json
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("conditions", nargs="+", type=Path,
                        help="per-condition result files (results/sweeps/<name>/<label>.json)")
    for path in parser.parse_args().conditions:
        print(describe(path))


if __name__ == "__main__":
    main()

"""A sweep run with ``--grid protocol.seed=...`` as one Markdown row per condition over seeds.

Each seed's summary is one 50-repeat condition; the row gives the mean of those per-seed
values and their range, so a reader sees how much of a difference between conditions is
larger than the difference between seeds.

    .venv/bin/python scripts/seed_summary.py docs/sweeps/punishment_mu_seeds.json

``--ratio`` prints the path ratio instead (mean test steps / optimal_steps, averaged over the
seeds, with its range), beside the shortest path, for comparing goals of different lengths.
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

SEED = re.compile(r"_?seed=\d+")


def seed_values(rows: list[dict], ratio_key: str | None = None) -> dict[str, object]:
    """The per-seed values a row averages: test steps, path ratio (``ratio_key`` of the
    summary, or mean steps / optimal_steps), success (%), and the diverged repeats."""
    return {"steps": [r["test_mean_steps"] for r in rows],
            "ratio": [r[ratio_key] if ratio_key else r["test_mean_steps"] / r["optimal_steps"]
                      for r in rows],
            "success": [100 * r["test_success_rate"] for r in rows],
            "diverged": sum(r["diverged_repeats"] for r in rows),
            "repeats": sum(r["repeats"] for r in rows)}


def print_ratio_rows(groups: dict[str, list[dict]]) -> None:
    """One row per condition: shortest path, mean test steps, their ratio and success, each
    averaged over the seeds; the ratio is what a goal of another length compares by."""
    print("| condition | seeds | shortest (steps) | test steps, mean | mean / shortest: mean "
          "(range) | test success %: mean (min) | diverged repeats |")
    print("|---|---|---|---|---|---|---|")
    for label, rows in groups.items():
        v = seed_values(rows)
        steps, ratio, success = v["steps"], v["ratio"], v["success"]
        diverged, repeats = v["diverged"], v["repeats"]
        print(f"| {label} | {len(rows)} | {rows[0]['optimal_steps']:.1f} | "
              f"{sum(steps) / len(steps):.1f} | {sum(ratio) / len(ratio):.2f} "
              f"({min(ratio):.2f}–{max(ratio):.2f}) | {sum(success) / len(success):.1f} "
              f"({min(success):.1f}) | {diverged}/{repeats} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("index", help="a sweep index file (docs/sweeps/<name>.json)")
    parser.add_argument("--ratio", action="store_true",
                        help="rows of the path ratio (mean test steps / optimal_steps)")
    args = parser.parse_args()
    index = json.loads(Path(args.index).read_text())
    groups: dict[str, list[dict]] = defaultdict(list)
    for condition in index["conditions"]:
        groups[SEED.sub("", condition["label"]) or "default"].append(condition["summary"])
    print(f"`{index['command']}`, summarised by `scripts/seed_summary.py"
          f"{' --ratio' if args.ratio else ''}`\n")
    if args.ratio:
        print_ratio_rows(groups)
        return
    print("| condition | seeds | test steps: mean of seeds (range) | × optimal (range) | "
          "test success %: mean (range) | diverged repeats |")
    print("|---|---|---|---|---|---|")
    for label, rows in groups.items():
        v = seed_values(rows, "steps_over_optimal")
        steps, ratio, success = v["steps"], v["ratio"], v["success"]
        diverged, repeats = v["diverged"], v["repeats"]
        print(f"| {label} | {len(rows)} | {sum(steps) / len(steps):.1f} ({min(steps):.1f}–"
              f"{max(steps):.1f}) | {min(ratio):.2f}–{max(ratio):.2f} | "
              f"{sum(success) / len(success):.1f} ({min(success):.1f}–{max(success):.1f}) | "
              f"{diverged}/{repeats} |")


if __name__ == "__main__":
    main()

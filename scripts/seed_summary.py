"""A sweep run with ``--grid protocol.seed=...`` as one Markdown row per condition over seeds.

Each seed's summary is one 50-repeat condition; the row gives the mean of those per-seed
values and their range, so a reader sees how much of a difference between conditions is
larger than the difference between seeds.

    .venv/bin/python scripts/seed_summary.py docs/sweeps/punishment_mu_seeds.json
"""

from __future__ import annotations

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

SEED = re.compile(r"_?seed=\d+")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("index", help="a sweep index file (docs/sweeps/<name>.json)")
    args = parser.parse_args()
    index = json.loads(Path(args.index).read_text())
    groups: dict[str, list[dict]] = defaultdict(list)
    for condition in index["conditions"]:
        groups[SEED.sub("", condition["label"]) or "default"].append(condition["summary"])
    print(f"`{index['command']}`, summarised by `scripts/seed_summary.py`\n")
    print("| condition | seeds | test steps: mean of seeds (range) | × optimal (range) | "
          "test success %: mean (range) | diverged repeats |")
    print("|---|---|---|---|---|---|")
    for label, rows in groups.items():
        steps = [r["test_mean_steps"] for r in rows]
        ratio = [r["steps_over_optimal"] for r in rows]
        success = [100 * r["test_success_rate"] for r in rows]
        diverged = sum(r["diverged_repeats"] for r in rows)
        repeats = sum(r["repeats"] for r in rows)
        print(f"| {label} | {len(rows)} | {sum(steps) / len(steps):.1f} ({min(steps):.1f}–"
              f"{max(steps):.1f}) | {min(ratio):.2f}–{max(ratio):.2f} | "
              f"{sum(success) / len(success):.1f} ({min(success):.1f}–{max(success):.1f}) | "
              f"{diverged}/{repeats} |")


if __name__ == "__main__":
    main()

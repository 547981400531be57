"""Whether re-run sweeps reproduce the committed ones: every condition's summary, exactly.

Compares the sweep index files present in both folders (by condition label; NaN equals NaN)
and names the conditions that differ. Exit status 1 if any does.

    .venv/bin/python scripts/compare_sweeps.py docs/sweeps results/verify
    .venv/bin/python scripts/compare_sweeps.py --shortest-rtol 1e-9 docs/sweeps results/verify

The shortest path (``optimal_steps`` and what is derived from it) comes from an SLSQP search
whose last digits follow the BLAS kernel numpy runs on; ``--shortest-rtol`` lets those fields
differ by that relative amount (and says so), while every learning result stays exact.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

SHORTEST_FIELDS = ("optimal_steps", "steps_over_optimal", "shortest_path_units")
"""Summary fields computed from the SLSQP shortest path."""


def same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def close_but_for_shortest(old: dict, new: dict, rtol: float) -> bool:
    """Equal apart from the shortest-path fields, which agree within ``rtol``."""
    if old.keys() != new.keys():
        return False
    for key in old:
        if key in SHORTEST_FIELDS:
            if not math.isclose(old[key], new[key], rel_tol=rtol):
                return False
        elif not same(old[key], new[key]):
            return False
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("committed", type=Path)
    parser.add_argument("rerun", type=Path)
    parser.add_argument("--shortest-rtol", type=float, default=0.0,
                        help="relative tolerance for the shortest-path fields (default exact)")
    args = parser.parse_args()
    differing = 0
    for new_file in sorted(args.rerun.glob("*.json")):
        old_file = args.committed / new_file.name
        if not old_file.exists():
            continue
        old = {c["label"]: c for c in json.loads(old_file.read_text())["conditions"]}
        new = {c["label"]: c for c in json.loads(new_file.read_text())["conditions"]}
        bad, near = [], 0
        for label in old:
            if label not in new:
                bad.append(label)
            elif not same(old[label]["summary"], new[label]["summary"]):
                if args.shortest_rtol and close_but_for_shortest(
                        old[label]["summary"], new[label]["summary"], args.shortest_rtol):
                    near += 1
                else:
                    bad.append(label)
        engines = sorted({e for c in new.values() for e in c["timing"].get("engines", ["?"])})
        print(f"{new_file.stem}: {len(old)} conditions, {len(bad)} differ"
              f"{' (' + ', '.join(bad) + ')' if bad else ''}"
              f"{f'; {near} only in the shortest path' if near else ''}"
              f"; engines {', '.join(engines)}")
        differing += len(bad)
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())

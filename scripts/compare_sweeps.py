"""Whether re-run sweeps reproduce the committed ones: every condition's summary, exactly.

Compares the sweep index files present in both folders (by condition label; NaN equals NaN)
and names the conditions that differ. Exit status 1 if any does.

    .venv/bin/python scripts/compare_sweeps.py docs/sweeps results/verify
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any


def same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("committed", type=Path)
    parser.add_argument("rerun", type=Path)
    args = parser.parse_args()
    differing = 0
    for new_file in sorted(args.rerun.glob("*.json")):
        old_file = args.committed / new_file.name
        if not old_file.exists():
            continue
        old = {c["label"]: c for c in json.loads(old_file.read_text())["conditions"]}
        new = {c["label"]: c for c in json.loads(new_file.read_text())["conditions"]}
        bad = [label for label in old
               if label not in new or not same(old[label]["summary"], new[label]["summary"])]
        engines = sorted({e for c in new.values() for e in c["timing"].get("engines", ["?"])})
        print(f"{new_file.stem}: {len(old)} conditions, {len(bad)} differ"
              f"{' (' + ', '.join(bad) + ')' if bad else ''}; engines {', '.join(engines)}")
        differing += len(bad)
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())

"""bench/bench_ray.py still runs (quick mode), checks the backends agree and writes its JSON;
no timing is asserted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_bench_ray_quick_runs(tmp_path: Path) -> None:
    out = tmp_path / "ray.json"
    done = subprocess.run([sys.executable, "bench/bench_ray.py", "--quick", "--engines", "numpy",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    row = data["engines"]["numpy"]
    assert data["quick"] is True and row["runs_identical"] is True
    assert set(row["seconds"]) == {"pool1", "pool2", "ray1_cold", "ray1_warm", "ray2_cold",
                                   "ray2_warm"}
    assert row["speedup_2cpus_pool"] > 0 and row["ray_over_pool_2cpus_warm"] > 0

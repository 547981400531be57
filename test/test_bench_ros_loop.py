"""The ROS loop benchmark still runs (one trial each way) and writes its JSON; no timing is
asserted (speed lives in the benchmark's own output, docs/BENCHMARKS.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_bench_ros_loop_runs(tmp_path: Path) -> None:
    out = tmp_path / "ros_loop.json"
    # in fast simulation: in wall time the first trial's 1000 steps at the URDF's pace
    # outlast the benchmark's minute per trial
    done = subprocess.run([sys.executable, "bench/bench_ros_loop.py", "--trials", "1",
                           "--domain", "88", "--real-time-factor", "10", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    data = json.loads(out.read_text())
    rows = data["results"]
    assert set(rows) == {"in_process", "dds_separate_processes", "dds_one_process"}
    for row in rows.values():
        assert row["trials"] == 1 and row["commands"] > 0 and row["seconds"] > 0
    assert "goal: >= 200 steps/s" in done.stdout

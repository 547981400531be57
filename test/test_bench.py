"""The benchmark script still runs (quick mode) and writes its JSON; no timing is asserted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_bench_core_quick_runs(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    done = subprocess.run([sys.executable, "bench/bench_core.py", "--quick", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["quick"] is True
    assert {row["grid"]["kernels"] for row in data["per_step"]} == {1000, 10000}
    assert data["condition"]["steps"] > 0 and data["baseline"]["steps"] > 0
    # Both engines ran the same condition and agreed on every trial.
    assert data["condition_compiled"]["engine"] == "compiled"
    assert data["condition"]["engine"] == "numpy"
    assert data["compiled_runs_identical"] is True

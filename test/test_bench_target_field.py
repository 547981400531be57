"""bench/bench_target_field.py still runs (quick mode) and writes its JSON; no timing is
asserted (timing goals live in the bench's ratios, docs/BENCHMARKS.md)."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_field_bench_runs_and_reports_every_size(tmp_path: Path) -> None:
    out = tmp_path / "field.json"
    done = subprocess.run([sys.executable, "bench/bench_target_field.py", "--quick", "--out",
                           str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["quick"] is True
    rows = data["field"]
    assert [row["kernels"] for row in rows] == [10_000, 30_000]
    for row in rows:
        assert 0 < row["slice_kernels"] < row["kernels"]
        assert row["memory_bytes"] == row["kernels"] * (7 + 1 + 8) * 8
        assert row["active_mean"] > 0 and row["lookup_update_us"] > 0
    assert rows[1]["diameters"][0] < rows[0]["diameters"][0]  # a larger field is a finer one
    engines = ["numpy", "compiled"] if importlib.util.find_spec("numba") else ["numpy"]
    assert data["engines"] == engines
    for engine in engines:
        key = "" if engine == "numpy" else "_compiled"
        assert data["baseline"][f"lookup_update{key}_us"] > 0
        for row in rows:
            for name in ("lookup_update{}_us", "lookup_update{}_warm_us",
                         "lookup_update{}_vs_baseline", "agent_step{}_us",
                         "agent_step{}_vs_baseline"):
                assert row[name.format(key)] > 0, name.format(key)
        goal = data["goal"][engine]
        assert goal["growth_span"] == [10_000, 30_000] and goal["growth"] > 0
        assert goal["met"] is False  # quick mode has no field of 100 000 kernels to judge
    if "compiled" in engines:
        assert all(row["compiled_vs_numpy"] > 0 for row in rows)
    assert (data["goal"]["us"], data["goal"]["min_kernels"]) == (50.0, 100_000)

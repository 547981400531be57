"""bench/bench_kinematics.py still runs (tiny call counts) and writes its JSON, and its
baselines compute the same thing as the package; no timing is asserted."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("scipy")

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "bench_kinematics.py"


def load_bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_kinematics", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_kinematics_smoke_run(tmp_path: Path) -> None:
    out = tmp_path / "kinematics.json"
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--calls", "20", "--warmup", "2", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "FK (forward)" in done.stdout and "IK cold" in done.stdout
    data = json.loads(out.read_text())
    assert data["calls"] == 20
    rows = data["results"]
    for name in ("fk", "parameters", "numpy_dh_fk", "pinocchio_frames_fk_only", "ik_warm",
                 "ik_cold", "scipy_ik_warm", "scipy_ik_cold"):
        assert rows[name]["calls"] == 20 and rows[name]["median_us"] > 0, name
    assert rows["numpy_dh_fk"]["max_parameter_gap"] < 1e-9
    assert rows["ik_warm"]["success_rate"] == 1.0  # requests come from reachable postures
    assert rows["ik_cold"]["success_rate"] == 1.0
    assert set(data["speed_up"]) == {"fk", "parameters", "ik_warm", "ik_cold"}
    assert all(isinstance(v, bool) for k, v in data["goals"].items() if k.endswith("_met"))
    assert 1.0 < data["warm_step_deg_median"] < 6.0


def test_bench_rejects_bad_counts() -> None:
    bench = load_bench()
    with pytest.raises(SystemExit):
        bench.main(["--calls", "0"])


def test_baselines_agree_with_the_package() -> None:
    """The numpy DH chain gives forward()'s points; scipy solves the same residual."""
    bench = load_bench()
    from reach_rl_ros.config import ArmKinematicsConfig
    from reach_rl_ros.robot.kinematics import ArmKinematics

    arm = ArmKinematics(bench.URDF, ArmKinematicsConfig.armar3("right"))
    dh, scipy_ik = bench.NumpyDH(), bench.ScipyIK(arm)
    rng = np.random.default_rng(1)
    for q in bench.postures(arm, rng, 10):
        state = arm.forward(q)
        shoulder, elbow, wrist, tcp, rotation, params = dh.forward(q)
        for got, want in ((shoulder, state.shoulder), (elbow, state.elbow),
                          (wrist, state.wrist), (tcp, state.tcp_position),
                          (rotation, state.tcp_rotation), (params, state.parameters)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        seed = bench.warm_seed(arm, q, rng)
        assert 1.0 < bench.parameter_change_deg(arm, seed, q) < 6.0
        joints, error = scipy_ik.solve(state.parameters, seed)
        assert error < arm.config.reach_tolerance_m
        assert np.all(joints >= arm.lower) and np.all(joints <= arm.upper)
        np.testing.assert_allclose(arm.parameters(joints), state.parameters, atol=1e-6)

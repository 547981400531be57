"""Benchmarks of the arm kinematics (ARMAR-III right arm): µs per FK and IK call.

Each figure is the median over many single calls, after a warm-up, each call on a different
posture. Baselines run in the same process (machines here are shared and noisy) and are
reported as ratios (baseline time / ours, so > 1 means ours is faster):

* FK (``forward``) and parameters-only against a plain-numpy DH chain of the same arm
  (reach_rl_ros.robot.armar3_urdf.DH_ROWS_RIGHT), which returns the same points and parameters;
* IK warm (seed = the posture of the previous learner step, ≈ 3° away in parameters) and IK
  cold (default seed) against ``scipy.optimize.least_squares`` on the same elbow + wrist
  residual, with the same joint bounds, seed and Pinocchio Jacobian.

    python bench/bench_kinematics.py                     # full run, writes bench/kinematics.json
    python bench/bench_kinematics.py --calls 20 --warmup 2 --out /tmp/k.json   # smoke run
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import scipy
from scipy.optimize import least_squares

from reach_rl_ros.config import ArmKinematicsConfig
from reach_rl_ros.robot import armar3_urdf
from reach_rl_ros.robot.kinematics import SOLVED, ArmKinematics
from reach_rl_ros.robot.sf_params import parameters_of_segments

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "armar3.urdf"
GOALS_US = {"fk": 20.0, "ik": 300.0}
"""The product side's targets per call."""
STEP_DEG = 3.0
"""Parameter change between the warm seed's posture and the request (one learner step)."""


# -- baseline FK: a plain-numpy DH chain ---------------------------------------------------------


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


class NumpyDH:
    """The ARMAR-III right arm written straight from its DH table, the textbook way (one 4×4
    standard-DH matrix per row, one matmul each); returns what ``forward`` returns."""

    def __init__(self) -> None:
        shoulder = np.eye(4)  # in simox_base, which is base_link turned about z
        shoulder[:3, 3] = np.add(armar3_urdf.ARMS_CENTER_XYZ, armar3_urdf.SHOULDER_XYZ["right"])
        yaw, roll = (math.radians(a) for a in armar3_urdf.ARM_BASE_ROTATION_DEG)
        self.base = (_rot_z(math.radians(armar3_urdf.SIMOX_YAW_DEG)) @ shoulder
                     @ _rot_z(yaw) @ _rot_x(roll))
        self.rows = [(math.radians(r.offset_deg), r.d_mm / 1000.0, r.a_mm / 1000.0,
                      math.cos(math.radians(r.alpha_deg)), math.sin(math.radians(r.alpha_deg)))
                     for r in armar3_urdf.DH_ROWS_RIGHT]
        self.tcp = np.eye(4)
        self.tcp[2, 3] = armar3_urdf.TCP_OFFSET_MM / 1000.0
        cfg = ArmKinematicsConfig.armar3("right")  # lateral, forward, up in base_link
        self.axes = np.array([cfg.lateral_axis, cfg.forward_axis, cfg.up_axis])

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """Shoulder, elbow, wrist, TCP position, TCP rotation and the four parameters."""
        T = self.base
        shoulder = T[:3, 3].copy()
        for i, (offset, d, a, ca, sa) in enumerate(self.rows):
            ct, st = math.cos(q[i] + offset), math.sin(q[i] + offset)
            T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                              [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])
            if i == 2:
                elbow = T[:3, 3].copy()
            elif i == 4:
                wrist = T[:3, 3].copy()
        T = T @ self.tcp
        params = parameters_of_segments(self.axes @ (elbow - shoulder),
                                        self.axes @ (wrist - elbow))
        return shoulder, elbow, wrist, T[:3, 3].copy(), T[:3, :3].copy(), params


# -- baseline IK: scipy least_squares on the same residual ---------------------------------------


class ScipyIK:
    """Bounded trust-region least squares (``trf``) on the 6-vector elbow + wrist residual over
    the four solved joints, with the Pinocchio Jacobian (no finite differences)."""

    def __init__(self, arm: ArmKinematics) -> None:
        self.arm = arm
        model = arm.model
        self.data = model.createData()
        cfg = arm.config
        ids = [model.getJointId(name) for name in cfg.joints]
        self.q_index = [model.joints[j].idx_q for j in ids]
        self.v_index = [model.joints[j].idx_v for j in ids[:SOLVED]]
        self.elbow_frame = model.getFrameId(cfg.elbow_frame)
        self.wrist_frame = model.getFrameId(cfg.wrist_frame)
        self.bounds = (arm.lower[:SOLVED], arm.upper[:SOLVED])

    def _q(self, x: np.ndarray, rest: np.ndarray) -> np.ndarray:
        q = np.zeros(self.arm.model.nq)
        q[self.q_index] = np.concatenate([x, rest])
        return q

    def solve(self, params: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, float]:
        """Joints and the largest elbow/wrist distance (m) from the requested points."""
        model, data, arm = self.arm.model, self.data, self.arm
        goal = np.concatenate(arm.targets(params))  # base_link is the world frame here
        rest = seed[SOLVED:]
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

        def residual(x: np.ndarray) -> np.ndarray:
            pin.forwardKinematics(model, data, self._q(x, rest))
            elbow = pin.updateFramePlacement(model, data, self.elbow_frame).translation
            wrist = pin.updateFramePlacement(model, data, self.wrist_frame).translation
            return np.concatenate([elbow, wrist]) - goal

        def jacobian(x: np.ndarray) -> np.ndarray:
            pin.computeJointJacobians(model, data, self._q(x, rest))
            j_elbow = pin.getFrameJacobian(model, data, self.elbow_frame, frame)[:3]
            j_wrist = pin.getFrameJacobian(model, data, self.wrist_frame, frame)[:3]
            return np.vstack([j_elbow, j_wrist])[:, self.v_index]

        fit = least_squares(residual, seed[:SOLVED], jac=jacobian, bounds=self.bounds,
                            method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12)
        r = fit.fun
        error = math.sqrt(max(float(r[:3] @ r[:3]), float(r[3:] @ r[3:])))
        return np.concatenate([fit.x, rest]), error


# -- workload -----------------------------------------------------------------------------------


def postures(arm: ArmKinematics, rng: np.random.Generator, count: int) -> np.ndarray:
    """Uniform inside the limits of the solved joints; held joints at their values."""
    q = rng.uniform(arm.lower, arm.upper, size=(count, 7))
    q[:, SOLVED:] = arm.held
    return q


def parameter_change_deg(arm: ArmKinematics, a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean norm of the parameter difference, yaws compared modulo a turn."""
    d = arm.parameters(a) - arm.parameters(b)
    d[[1, 3]] = (d[[1, 3]] + math.pi) % (2 * math.pi) - math.pi
    return math.degrees(float(np.linalg.norm(d)))


def warm_seed(arm: ArmKinematics, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A posture ≈ STEP_DEG away from ``q`` in parameter space, in a random joint direction
    (scaled once, linearly, from a 0.5° probe)."""
    direction = np.zeros(7)
    direction[:SOLVED] = rng.normal(size=SOLVED)
    direction /= np.linalg.norm(direction)
    probe = math.radians(0.5)
    change = parameter_change_deg(arm, arm.clamp(q + probe * direction), q)
    scale = probe * STEP_DEG / change if change > 1e-9 else probe
    return arm.clamp(q + scale * direction)


def time_calls(function: Callable[..., Any], inputs: Sequence[tuple[Any, ...]],
               warmup: int) -> tuple[np.ndarray, list[Any]]:
    """µs of each call (after ``warmup`` untimed calls) and the results."""
    for args in inputs[:warmup]:
        function(*args)
    times = np.empty(len(inputs))
    results = []
    clock = time.perf_counter_ns
    for i, args in enumerate(inputs):
        start = clock()
        out = function(*args)
        times[i] = clock() - start
        results.append(out)
    return times / 1000.0, results


def summary(times: np.ndarray) -> dict[str, float]:
    return {"median_us": float(np.median(times)), "p90_us": float(np.percentile(times, 90)),
            "mean_us": float(times.mean()), "calls": len(times)}


def run(calls: int, warmup: int, seed: int = 0) -> dict[str, Any]:
    arm = ArmKinematics(URDF, ArmKinematicsConfig.armar3("right"))
    rng = np.random.default_rng(seed)
    qs = postures(arm, rng, calls)
    params = [arm.parameters(q) for q in qs]
    seeds = [warm_seed(arm, q, rng) for q in qs]
    steps = [parameter_change_deg(arm, s, q) for s, q in zip(seeds, qs)]
    dh, scipy_ik = NumpyDH(), ScipyIK(arm)
    tol = arm.config.reach_tolerance_m
    arm.solve(params[0])  # (structured seed tables are built on the first hard request)

    model, data = arm.model, arm.data
    rows: dict[str, Any] = {}
    fk_in = [(q,) for q in qs]
    t, _ = time_calls(arm.forward, fk_in, warmup)
    rows["fk"] = summary(t)
    t, _ = time_calls(arm.parameters, fk_in, warmup)
    rows["parameters"] = summary(t)
    t, out = time_calls(dh.forward, fk_in, warmup)
    rows["numpy_dh_fk"] = summary(t)
    rows["numpy_dh_fk"]["max_parameter_gap"] = max(
        float(np.abs(o[-1] - p).max()) for o, p in zip(out, params))
    t, _ = time_calls(lambda q: pin.framesForwardKinematics(model, data, q), fk_in, warmup)
    rows["pinocchio_frames_fk_only"] = summary(t)

    for name, ik_in in (("warm", [(p, s) for p, s in zip(params, seeds)]),
                        ("cold", [(p, None) for p in params])):
        t, out = time_calls(arm.solve, ik_in, warmup)
        rows[f"ik_{name}"] = summary(t) | {
            "success_rate": float(np.mean([r.reachable for r in out])),
            "median_iterations": float(np.median([r.iterations for r in out])),
            "median_error_m": float(np.median([r.position_error_m for r in out]))}
        scipy_in = [(p, arm.middle if s is None else s) for p, s in ik_in]
        t, out = time_calls(scipy_ik.solve, scipy_in, warmup)
        rows[f"scipy_ik_{name}"] = summary(t) | {
            "success_rate": float(np.mean([error <= tol for _, error in out])),
            "median_error_m": float(np.median([error for _, error in out]))}

    ratios = {
        "fk": rows["numpy_dh_fk"]["median_us"] / rows["fk"]["median_us"],
        "parameters": rows["numpy_dh_fk"]["median_us"] / rows["parameters"]["median_us"],
        "ik_warm": rows["scipy_ik_warm"]["median_us"] / rows["ik_warm"]["median_us"],
        "ik_cold": rows["scipy_ik_cold"]["median_us"] / rows["ik_cold"]["median_us"],
    }
    goals = {
        "fk_us": GOALS_US["fk"], "ik_us": GOALS_US["ik"],
        "fk_met": rows["fk"]["median_us"] < GOALS_US["fk"],
        "parameters_met": rows["parameters"]["median_us"] < GOALS_US["fk"],
        "ik_warm_met": rows["ik_warm"]["median_us"] < GOALS_US["ik"],
        "ik_cold_met": rows["ik_cold"]["median_us"] < GOALS_US["ik"],
    }
    return {
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "pinocchio": pin.__version__, "scipy": scipy.__version__,
                    "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count()},
        "arm": "ARMAR-III right (urdf/armar3.urdf)",
        "calls": calls, "warmup": warmup, "seed": seed,
        "warm_step_deg_median": float(np.median(steps)),
        "results": rows, "speed_up": ratios, "goals": goals,
    }


def print_table(out: dict[str, Any]) -> None:
    r, x = out["results"], out["speed_up"]
    print(f"ARMAR-III right arm, {out['calls']} calls per row, µs per call (warm step "
          f"{out['warm_step_deg_median']:.1f}° median); speed-up = baseline / ours")
    print(f"{'case':<16} {'median':>8} {'p90':>8} {'baseline':<20} {'median':>8} "
          f"{'speed-up':>9} {'reached':>9} {'goal':>6} {'met':>4}")
    lines = [
        ("FK (forward)", "fk", "numpy DH", "numpy_dh_fk", "fk", "fk"),
        ("parameters only", "parameters", "numpy DH", "numpy_dh_fk", "parameters", "fk"),
        ("IK warm", "ik_warm", "scipy least_squares", "scipy_ik_warm", "ik_warm", "ik"),
        ("IK cold", "ik_cold", "scipy least_squares", "scipy_ik_cold", "ik_cold", "ik"),
    ]
    for label, ours, base_label, base, ratio, goal in lines:
        reached = "–"
        if ours.startswith("ik"):
            reached = (f"{100 * r[ours]['success_rate']:.0f}/"
                       f"{100 * r[base]['success_rate']:.0f}%")
        met = "yes" if r[ours]["median_us"] < GOALS_US[goal] else "NO"
        print(f"{label:<16} {r[ours]['median_us']:>8.1f} {r[ours]['p90_us']:>8.1f} "
              f"{base_label:<20} {r[base]['median_us']:>8.1f} {x[ratio]:>8.2f}× "
              f"{reached:>9} {'<' + str(int(GOALS_US[goal])):>6} {met:>4}")
    print(f"pinocchio framesForwardKinematics alone: "
          f"{r['pinocchio_frames_fk_only']['median_us']:.1f} µs; reached = ours/baseline")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=2000, help="timed calls per row")
    parser.add_argument("--warmup", type=int, default=200, help="untimed calls first")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(Path(__file__).with_name("kinematics.json")))
    args = parser.parse_args(argv)
    if args.calls < 1 or args.warmup < 0:
        parser.error("--calls must be >= 1 and --warmup >= 0")
    out = run(args.calls, args.warmup, args.seed)
    print_table(out)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

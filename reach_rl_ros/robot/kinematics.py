"""Arm kinematics with Pinocchio: joints ↔ the four Soechting–Flanders parameters.

This is the only module of the package that imports Pinocchio. One :class:`ArmKinematics`
serves any arm with a 3-2-2 shoulder/elbow/wrist chain, configured by joint and frame names
(:class:`~reach_rl_ros.config.components.ArmKinematicsConfig`): both arms of urdf/armar3.urdf, and
example-robot-data's ``human`` model.

- Forward: the parameters come from the shoulder→elbow and elbow→wrist-centre directions in
  the shoulder-centred frame; the hand pose is the TCP frame's.
- Inverse: the parameters fix the elbow point E = S + L_u·u and the wrist centre
  W = E + L_f·f. Damped least squares on those two points over the four solved joints
  (shoulder and elbow flexion), warm-started from a seed posture and clamped to the joint
  limits, recovers them. We use an iterative solver rather than a closed form because the
  small offsets in ARMAR-III's arm (20 mm at the elbow, 7.5 mm in the forearm) couple the
  directions to the humeral rotation, and because the same code must serve other robots.
  From a near seed it converges in a few iterations; when the point pair cannot be met inside
  the limits, the result says how far off it stays and which joints sit on a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from reach_rl_ros.config import ArmKinematicsConfig
from reach_rl_ros.robot.sf_params import (
    natural_posture,
    parameters_of_segments,
    segment_directions,
    unwrap_yaws,
)

SOLVED = 4
"""Joints solved by IK: three shoulder joints and elbow flexion; the rest are held."""
STRUCTURED_SEED_ITERATIONS = 15
"""Iteration budget per structured seed (they converge in ≤ 6 when a solution exists)."""


class UnreachableError(ValueError):
    """No posture inside the joint limits realises the requested parameters."""


@dataclass(slots=True)  # not frozen: frozen dataclasses cost microseconds per FK call
class ArmState:
    """What forward kinematics says about one posture (base frame, metres, radians)."""

    parameters: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    tcp_position: np.ndarray
    tcp_rotation: np.ndarray


@dataclass(frozen=True)
class IKResult:
    """The outcome of one inverse-kinematics request; ``joints`` are always inside the limits."""

    joints: np.ndarray
    reachable: bool
    position_error_m: float
    """Largest distance of the elbow or wrist centre from its requested point."""
    direction_error_deg: float
    """Largest angle between a requested and an achieved segment direction."""
    limited_joints: tuple[str, ...]
    """Solved joints that ended on a limit (the reason when ``reachable`` is false)."""
    iterations: int

    def explain(self) -> str:
        if self.reachable:
            return "reachable"
        limits = ", ".join(self.limited_joints) or "none (no convergence)"
        return (f"unreachable within the joint limits: best posture is "
                f"{self.position_error_m * 1000:.1f} mm / {self.direction_error_deg:.2f}° off; "
                f"joints on a limit: {limits}")


class ArmKinematics:
    """Forward and inverse kinematics of one arm of a URDF model."""

    def __init__(self, urdf: str | Path, config: ArmKinematicsConfig | None = None) -> None:
        """``urdf`` is a file path or the URDF XML itself (e.g. a robot_description)."""
        self.config = config or ArmKinematicsConfig()
        cfg = self.config
        full = _load_model(urdf)
        missing = [name for name in cfg.joints if not full.existJointName(name)]
        if missing:
            known = ", ".join(full.names[1:])
            raise ValueError(f"joints not in the model: {', '.join(missing)}; it has {known}")
        keep = {full.getJointId(name) for name in cfg.joints}
        for name in cfg.joints:
            joint = full.joints[full.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ValueError(f"joint {name} is not a bounded 1-DoF joint "
                                 f"({joint.shortname()})")
        lock = [j for j in range(1, full.njoints) if j not in keep]
        reference = pin.neutral(full)
        self.model = pin.buildReducedModel(full, lock, reference) if lock else full
        self.data = self.model.createData()
        model = self.model
        ids = [model.getJointId(name) for name in cfg.joints]
        self._q_index = np.array([model.joints[j].idx_q for j in ids])
        self._q_in_order = bool(model.nq == len(ids)
                                and np.array_equal(self._q_index, np.arange(len(ids))))
        v_solved = [model.joints[j].idx_v for j in ids[:SOLVED]]
        contiguous = v_solved == list(range(v_solved[0], v_solved[0] + SOLVED))
        self._v_solved: slice | np.ndarray = (slice(v_solved[0], v_solved[0] + SOLVED)
                                              if contiguous else np.array(v_solved))
        self.joint_names: tuple[str, ...] = tuple(cfg.joints)
        self.lower = np.asarray(model.lowerPositionLimit)[self._q_index].copy()
        self.upper = np.asarray(model.upperPositionLimit)[self._q_index].copy()
        if np.any(self.lower > self.upper) or not np.all(np.isfinite(self.lower)):
            raise ValueError(f"joint limits of {self.joint_names} are missing or inverted")
        frames = {}
        for key in ("base_frame", "shoulder_frame", "elbow_frame", "wrist_frame", "tcp_frame"):
            name = getattr(cfg, key)
            if not model.existFrame(name):
                raise ValueError(f"frame {name!r} ({key}) is not in the model")
            frames[key] = model.getFrameId(name)
        self._base, self._shoulder = frames["base_frame"], frames["shoulder_frame"]
        self._elbow, self._wrist, self._tcp = (frames["elbow_frame"], frames["wrist_frame"],
                                               frames["tcp_frame"])
        self.held = np.radians(np.asarray(cfg.held_joints_deg))
        bad = [f"{n} = {np.degrees(v):.2f}°" for n, v, lo, hi in
               zip(self.joint_names[SOLVED:], self.held, self.lower[SOLVED:],
                   self.upper[SOLVED:]) if not lo <= v <= hi]
        if bad:
            raise ValueError(f"held joint values outside the limits: {', '.join(bad)}")
        self._axes = np.array([cfg.lateral_axis, cfg.forward_axis, cfg.up_axis])
        pin.framesForwardKinematics(model, self.data, self._model_q(np.zeros(7)))
        base = self.data.oMf[self._base]  # fixed: only locked joints could move it
        self._base_rotation, self._base_origin = base.rotation.copy(), base.translation.copy()
        self._base_is_world = bool(np.allclose(self._base_rotation, np.eye(3), atol=0.0)
                                   and not self._base_origin.any())
        self.middle = self.clamp(0.5 * (self.lower + self.upper))
        self._shoulder_known = False
        state = self.forward(self.middle)
        self.shoulder = state.shoulder  # fixed: no arm joint moves the shoulder centre
        self._shoulder_world = self._base_rotation @ self.shoulder + self._base_origin
        self._shoulder_list = self.shoulder.tolist()
        self._axes_list = self._axes.tolist()
        self._shoulder_known = True  # forward() reuses it from now on
        self._axes_world = self._axes @ self._base_rotation.T  # world vector → SF axes
        self._lower_solved = self.lower[:SOLVED].tolist()
        self._upper_solved = self.upper[:SOLVED].tolist()
        self.upper_arm_length = float(np.linalg.norm(state.elbow - state.shoulder))
        self.forearm_length = float(np.linalg.norm(state.wrist - state.elbow))
        self._shoulder_joint = ids[2]  # the body the three shoulder joints turn
        self._elbow_table: tuple[np.ndarray, ...] | None = None
        self._shoulder_table: tuple[np.ndarray, np.ndarray] | None = None
        self._shoulder_zero_rotation = np.eye(3)

    # -- helpers -----------------------------------------------------------------------------
    def clamp(self, joints: np.ndarray) -> np.ndarray:
        """A full 7-joint posture with the held joints set and everything inside the limits."""
        q = np.array(joints, dtype=float, copy=True)
        q[SOLVED:] = self.held
        return np.clip(q, self.lower, self.upper)

    def _model_q(self, joints: np.ndarray) -> np.ndarray:
        if self._q_in_order:
            return joints
        q = np.zeros(self.model.nq)
        q[self._q_index] = joints
        return q

    def _check_joints(self, joints: np.ndarray) -> np.ndarray:
        q = np.asarray(joints, dtype=float)
        if q.shape != (len(self.joint_names),):
            raise ValueError(f"expected {len(self.joint_names)} joint values "
                             f"({', '.join(self.joint_names)}), got shape {q.shape}")
        if not all(map(math.isfinite, q.tolist())):  # scalar test: cheaper than np.isfinite
            raise ValueError(f"joint values must be finite, got {q}")
        return q

    def to_shoulder_frame(self, point: np.ndarray) -> np.ndarray:
        """A base-frame point (or (n, 3) points) in the shoulder-centred SF frame."""
        p = np.asarray(point, dtype=float)
        if p.shape[-1:] != (3,):  # else a scalar or 1-element point would broadcast silently
            raise ValueError(f"point must have 3 coordinates, got shape {p.shape}")
        return (p - self.shoulder) @ self._axes.T

    # -- forward -----------------------------------------------------------------------------
    def forward(self, joints: np.ndarray, reference: np.ndarray | None = None) -> ArmState:
        """FK of a 7-joint posture; yaws are unwrapped toward ``reference`` when given."""
        q = self._check_joints(joints)
        model, data = self.model, self.data
        if self._base_is_world and self._shoulder_known:
            # The hot path: three frames updated, one fresh 4×4 for the TCP (Pinocchio's
            # translation/rotation are views into its data), scalar maths for the parameters.
            pin.forwardKinematics(model, data, self._model_q(q))
            e_list = pin.updateFramePlacement(model, data, self._elbow).translation.tolist()
            w_list = pin.updateFramePlacement(model, data, self._wrist).translation.tolist()
            pose = pin.updateFramePlacement(model, data, self._tcp).homogeneous
            tcp, rotation = pose[:3, 3], pose[:3, :3]
            params = self._parameters_of_points(e_list, w_list)
            s, e, w = self.shoulder.copy(), np.array(e_list), np.array(w_list)
        else:
            pin.framesForwardKinematics(model, data, self._model_q(q))
            oMf = data.oMf
            pose = oMf[self._tcp].homogeneous
            tcp, rotation = pose[:3, 3], pose[:3, :3]
            s = (self._shoulder_world if self._shoulder_known
                 else oMf[self._shoulder].translation.copy())
            e, w = oMf[self._elbow].translation.copy(), oMf[self._wrist].translation.copy()
            if not self._base_is_world:
                to_base, origin = self._base_rotation.T, self._base_origin
                s, e, w, tcp = (to_base @ (p - origin) for p in (s, e, w, tcp))
                rotation = to_base @ rotation
            params = parameters_of_segments(self._axes @ (e - s), self._axes @ (w - e))
        if reference is not None:
            params = unwrap_yaws(params, np.asarray(reference, dtype=float))
        return ArmState(params, s, e, w, tcp, rotation)

    def _parameters_of_points(self, elbow: list[float], wrist: list[float]) -> np.ndarray:
        """The four parameters from elbow and wrist points (base = world), in scalar maths."""
        sx, sy, sz = self._shoulder_list
        ex, ey, ez = elbow
        wx, wy, wz = wrist
        ux, uy, uz = ex - sx, ey - sy, ez - sz
        fx, fy, fz = wx - ex, wy - ey, wz - ez
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self._axes_list
        ul, uf, uu = a0 * ux + a1 * uy + a2 * uz, b0 * ux + b1 * uy + b2 * uz, \
            c0 * ux + c1 * uy + c2 * uz
        fl, ff, fu = a0 * fx + a1 * fy + a2 * fz, b0 * fx + b1 * fy + b2 * fz, \
            c0 * fx + c1 * fy + c2 * fz
        nu = math.sqrt(ul * ul + uf * uf + uu * uu)
        nf = math.sqrt(fl * fl + ff * ff + fu * fu)
        return np.array([math.acos(max(-1.0, min(1.0, -uu / nu))), math.atan2(ul, uf),
                         math.acos(max(-1.0, min(1.0, fu / nf))), math.atan2(fl, ff)])

    def parameters(self, joints: np.ndarray) -> np.ndarray:
        """The four parameters alone (radians): :meth:`forward` without the hand pose."""
        if not (self._base_is_world and self._shoulder_known):
            return self.forward(joints).parameters
        q = self._check_joints(joints)
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, self._model_q(q))
        elbow = pin.updateFramePlacement(model, data, self._elbow).translation.tolist()
        wrist = pin.updateFramePlacement(model, data, self._wrist).translation.tolist()
        return self._parameters_of_points(elbow, wrist)

    # -- inverse -----------------------------------------------------------------------------
    def targets(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The elbow and wrist-centre points (base frame) that ``params`` ask for."""
        p = np.asarray(params, dtype=float)
        if p.shape != (4,):
            raise ValueError(f"expected the four arm parameters, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError(f"arm parameters must be finite, got {p}")
        upper, fore = segment_directions(p)
        elbow = self.shoulder + self.upper_arm_length * (self._axes.T @ upper)
        return elbow, elbow + self.forearm_length * (self._axes.T @ fore)

    def solve(self, params: np.ndarray, seed: np.ndarray | None = None) -> IKResult:
        """Joints for ``params`` (radians): from ``seed`` (default: mid-range) first, then from
        structured seeds (see :meth:`_structured_seeds`); the best result if none converges.

        Structured seeds start next to a solution when there is one, so each gets a short
        iteration budget: that keeps an unreachable request to a few milliseconds.
        """
        elbow, wrist = self.targets(params)
        goals = (self._base_rotation @ elbow + self._base_origin,
                 self._base_rotation @ wrist + self._base_origin, *segment_directions(params))
        first = self.middle if seed is None else self.clamp(self._check_joints(seed))
        best: IKResult | None = None
        total = 0
        start: np.ndarray | None = first
        budget = self.config.ik_max_iterations
        candidates: list[np.ndarray] | None = None
        while start is not None:
            result = self._solve_from(start, goals, budget)
            total += result.iterations
            if best is None or result.position_error_m < best.position_error_m:
                best = result
            if result.reachable:
                break
            if candidates is None:
                candidates = self._structured_seeds(elbow, wrist)
                budget = min(budget, STRUCTURED_SEED_ITERATIONS)
            start = candidates.pop(0) if candidates else None
        assert best is not None
        return IKResult(best.joints, best.reachable, best.position_error_m,
                        best.direction_error_deg, best.limited_joints, total)

    def joints_for(self, params: np.ndarray, seed: np.ndarray | None = None) -> np.ndarray:
        """Like :meth:`solve`, but raises :class:`UnreachableError` instead of a result."""
        result = self.solve(params, seed)
        if not result.reachable:
            raise UnreachableError(f"parameters {np.degrees(params).round(2)}°: "
                                   f"{result.explain()}")
        return result.joints

    def _solve_from(self, start: np.ndarray, goals: tuple[np.ndarray, ...],
                    budget: int | None = None) -> IKResult:
        """Damped Gauss–Newton on the elbow and wrist points, clamped to the limits.

        The loop keeps numpy calls few and solves the 4×4 normal equations with scalar math:
        at this size numpy's per-call overhead, not arithmetic, is the cost.
        """
        cfg, model, data = self.config, self.model, self.data
        q = start.copy()
        lo, hi = self._lower_solved, self._upper_solved
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        goal_elbow, goal_wrist, upper, fore = goals
        damping = cfg.ik_damping**2
        columns = self._v_solved
        oMf = data.oMf
        def residuals() -> tuple[np.ndarray, np.ndarray, float]:
            """Elbow and wrist residuals after a kinematics update, and the larger norm."""
            pin.updateFramePlacement(model, data, self._elbow)
            pin.updateFramePlacement(model, data, self._wrist)
            r_e = goal_elbow - oMf[self._elbow].translation
            r_w = goal_wrist - oMf[self._wrist].translation
            return r_e, r_w, math.sqrt(max(float(r_e @ r_e), float(r_w @ r_w)))

        error = math.inf
        iterations = 0
        stuck = False
        for _ in range(cfg.ik_max_iterations if budget is None else budget):
            iterations += 1
            pin.computeJointJacobians(model, data, self._model_q(q))
            r_elbow, r_wrist, error = residuals()
            if error <= cfg.ik_tolerance_m or stuck:
                break
            j_elbow = pin.getFrameJacobian(model, data, self._elbow, frame)[:3, columns]
            j_wrist = pin.getFrameJacobian(model, data, self._wrist, frame)[:3, columns]
            normal = j_elbow.T @ j_elbow + j_wrist.T @ j_wrist
            rhs = j_elbow.T @ r_elbow + j_wrist.T @ r_wrist
            a, b = normal.tolist(), rhs.tolist()
            step = _solve_spd4(a, b, damping)
            pinned = [i for i in range(SOLVED) if (q[i] <= lo[i] and step[i] < 0.0)
                      or (q[i] >= hi[i] and step[i] > 0.0)]
            if pinned:  # active set: joints pressing on a limit leave the system
                for i in pinned:
                    a[i] = [0.0] * SOLVED
                    for row in a:
                        row[i] = 0.0
                    a[i][i], b[i] = 1.0, 0.0
                step = _solve_spd4(a, b, damping)
            largest = max(abs(v) for v in step)
            scale = 0.5 / largest if largest > 0.5 else 1.0  # radians: no wild first steps
            moved = 0.0
            for i in range(SOLVED):
                old = float(q[i])
                value = min(max(old + scale * step[i], lo[i]), hi[i])
                moved = max(moved, abs(value - old))
                q[i] = value
            stuck = moved < 1e-13  # pinned on the limits: one last residual, then stop
        else:  # out of iterations: the last step moved q after its residual; measure q itself
            pin.forwardKinematics(model, data, self._model_q(q))
            error = residuals()[2]
        elbow = oMf[self._elbow].translation
        achieved_upper = self._axes_world @ (elbow - self._shoulder_world)
        achieved_fore = self._axes_world @ (oMf[self._wrist].translation - elbow)
        direction_error = max(_angle_deg(upper, achieved_upper), _angle_deg(fore, achieved_fore))
        reachable = error <= cfg.reach_tolerance_m
        on_limit = () if reachable else tuple(
            name for name, v, a, b in zip(self.joint_names[:SOLVED], q[:SOLVED].tolist(), lo, hi)
            if v <= a + 1e-9 or v >= b - 1e-9)
        return IKResult(q, reachable, error, direction_error, on_limit, iterations)

    def _structured_seeds(self, elbow: np.ndarray, wrist: np.ndarray) -> list[np.ndarray]:
        """Starting points from the arm's structure, for when the given seed fails.

        The shoulder joints turn about one point S, so |W − S| depends on the elbow joint
        alone: a 1-D table inverts it (every branch). For each elbow value, the shoulder
        rotation that carries the elbow and wrist points onto the requested ones follows
        from two vectors (triad), and a table over the three shoulder joints gives the
        nearest shoulder postures. The local solver then only polishes.
        """
        if self._elbow_table is None:
            self._build_seed_tables()
        assert self._elbow_table is not None and self._shoulder_table is not None
        elbow_values, reach, upper_vectors, wrist_vectors = self._elbow_table
        s = self.shoulder
        a_goal, b_goal = elbow - s, wrist - s
        gap = reach - float(np.linalg.norm(b_goal))
        crossings = np.flatnonzero(np.sign(gap[:-1]) * np.sign(gap[1:]) <= 0)
        shoulder_joints, rotations = self._shoulder_table
        seeds = []
        for i in crossings[:4]:
            t = gap[i] / (gap[i] - gap[i + 1]) if gap[i] != gap[i + 1] else 0.0
            q4 = elbow_values[i] + t * (elbow_values[i + 1] - elbow_values[i])
            a0 = upper_vectors[i] + t * (upper_vectors[i + 1] - upper_vectors[i])
            b0 = wrist_vectors[i] + t * (wrist_vectors[i + 1] - wrist_vectors[i])
            relative = _triad(a_goal, b_goal) @ _triad(a0, b0).T
            wanted = (relative @ self._shoulder_zero_rotation).ravel()
            diff = rotations - wanted
            distances = np.einsum("nd,nd->n", diff, diff)
            near = np.argpartition(distances, 64)[:64]
            order = near[np.argsort(distances[near], kind="stable")]
            for row in _distinct(shoulder_joints, order, keep=3, apart=0.5):
                q = self.middle.copy()
                q[:3] = shoulder_joints[row]
                q[3] = q4
                seeds.append(self.clamp(q))
        return seeds

    def _build_seed_tables(self, elbow_points: int = 721, per_shoulder_joint: int = 16) -> None:
        """The elbow-reach and shoulder-rotation tables (built once, on the first hard case)."""
        model, data = self.model, self.data
        base_t = self._base_rotation.T
        elbow_values = np.linspace(self.lower[3], self.upper[3], elbow_points)
        reach = np.empty(elbow_points)
        uppers, wrists = np.empty((elbow_points, 3)), np.empty((elbow_points, 3))
        q = self.clamp(np.zeros(len(self.joint_names)))
        q[:3] = 0.0  # the shoulder's own zero (may lie outside its limits; FK does not mind)
        for i, value in enumerate(elbow_values):
            q[3] = value
            state = self.forward(q)
            uppers[i] = state.elbow - state.shoulder
            wrists[i] = state.wrist - state.shoulder
            reach[i] = np.linalg.norm(wrists[i])
        pin.framesForwardKinematics(model, data, self._model_q(q))
        self._shoulder_zero_rotation = base_t @ data.oMi[self._shoulder_joint].rotation
        axes = [self.lower[i] + (np.arange(per_shoulder_joint) + 0.5) / per_shoulder_joint
                * (self.upper[i] - self.lower[i]) for i in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        rotations = np.empty((len(grid), 9))
        q = self.middle.copy()
        for row, joints in enumerate(grid):
            q[:3] = joints
            pin.forwardKinematics(model, data, self._model_q(q))
            rotations[row] = (base_t @ data.oMi[self._shoulder_joint].rotation).ravel()
        self._elbow_table = (elbow_values, reach, uppers, wrists)
        self._shoulder_table = (grid, rotations)

    # -- natural posture -------------------------------------------------------------------------
    def natural_posture(self, target: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Soechting–Flanders parameters of the human-like posture pointing at a base-frame
        target (metres); see :func:`reach_rl_ros.robot.sf_params.natural_posture` (ValueError
        for a target at the shoulder, where there is no direction to point in)."""
        return natural_posture(self.to_shoulder_frame(target), scale)


def _solve_spd4(a: list[list[float]], b: list[float], damping: float) -> list[float]:
    """Solve (A + damping·I) x = b for a symmetric positive semi-definite 4×4 A.

    Cholesky written out in scalar math: at 4×4, numpy.linalg.solve's call overhead is
    several times the arithmetic.
    """
    tiny = 1e-300
    l00 = math.sqrt(max(a[0][0] + damping, tiny))
    l10 = a[1][0] / l00
    l20 = a[2][0] / l00
    l30 = a[3][0] / l00
    l11 = math.sqrt(max(a[1][1] + damping - l10 * l10, tiny))
    l21 = (a[2][1] - l20 * l10) / l11
    l31 = (a[3][1] - l30 * l10) / l11
    l22 = math.sqrt(max(a[2][2] + damping - l20 * l20 - l21 * l21, tiny))
    l32 = (a[3][2] - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(max(a[3][3] + damping - l30 * l30 - l31 * l31 - l32 * l32, tiny))
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    y3 = (b[3] - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return [x0, x1, x2, x3]


def _distinct(points: np.ndarray, order: np.ndarray, keep: int, apart: float) -> list[int]:
    """The first ``keep`` rows of ``order`` lying ``apart`` (max-norm) from those chosen
    before: one representative per solution branch (a rotation has two Euler branches)."""
    chosen: list[int] = []
    for row in order.tolist():
        if all(np.abs(points[row] - points[c]).max() > apart for c in chosen):
            chosen.append(row)
            if len(chosen) == keep:
                break
    return chosen


def _triad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The orthonormal frame (columns) of a and the plane of a and b."""
    t1 = a / np.linalg.norm(a)
    t2 = np.cross(a, b)
    t2 /= max(float(np.linalg.norm(t2)), 1e-300)
    return np.column_stack([t1, t2, np.cross(t1, t2)])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    norms = math.sqrt((ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz))
    cos = (ax * bx + ay * by + az * bz) / norms
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def _load_model(urdf: str | Path) -> pin.Model:
    text = str(urdf)
    if text.lstrip().startswith("<"):
        try:
            return pin.buildModelFromXML(text)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"could not parse the URDF text: {exc}") from exc
    path = Path(text)
    if not path.is_file():
        raise ValueError(f"URDF file not found: {path}")
    try:
        return pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ValueError(f"could not load the URDF {path}: {exc}") from exc

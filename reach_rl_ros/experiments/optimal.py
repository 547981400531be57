"""The physical limit of a reaching task: the shortest path and a noisy straight-line oracle.

Step counts only mean something against the shortest possible path in the learner's own
space: ``optimal_steps`` is the straight-line distance (in kernel units) from the start to the
nearest posture whose hand touches the target, divided by the step length. The oracle walks
that line with the learner's own smoothing, noise and retry rule, which shows what the
movement model alone costs on top of it.

This module uses scipy (SLSQP for the constrained nearest-posture search); the learning core
does not depend on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from reach_rl_ros.config import ActionConfig, LearningConfig, PathLimitConfig, RewardConfig
from reach_rl_ros.core.actions import NormalStreams
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.learners.batch import TrialStepper


@dataclass(frozen=True)
class ShortestPath:
    posture: np.ndarray
    """The touching posture nearest to the start (kernel units)."""
    distance: float
    """Its distance from the start (kernel units)."""

    def steps(self, step_length: float) -> float:
        return self.distance / step_length


def nearest_touching_posture(env: Environment, target: np.ndarray, radius: float,
                             samples: int = 20000, starts: int = 24,
                             seed: int = 12345) -> ShortestPath:
    """min ‖s − start‖ subject to ‖hand(s) − target‖ ≤ radius and the joint bounds."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    start = np.asarray(env.start, dtype=float)
    if env.distance(start[None])[0] <= radius:
        return ShortestPath(posture=start.copy(), distance=0.0)
    scale = float(np.max(env.high - env.low))
    lows, highs = env.low, env.high
    candidates = rng.uniform(lows, highs, size=(samples, env.dims))
    # Pull random postures toward the start so that near solutions are well represented too.
    mix = rng.uniform(0.0, 1.0, size=(samples, 1))
    candidates = np.vstack([candidates, start + mix * (candidates - start)])
    dist = env.distance(candidates)
    near = candidates[dist <= radius * 1.5]
    if near.shape[0] == 0:
        near = candidates[np.argsort(dist)[:starts]]
    order = np.argsort(np.linalg.norm(near - start, axis=1))[:starts]

    def objective(x: np.ndarray) -> float:
        return float(np.sum((x - start) ** 2)) / scale**2

    def gradient(x: np.ndarray) -> np.ndarray:
        return 2.0 * (x - start) / scale**2

    def touching(x: np.ndarray) -> float:
        return (radius**2 - float(env.distance(x[None])[0]) ** 2) * 100.0

    best: ShortestPath | None = None
    bounds = list(zip(lows, highs))
    for x0 in near[order]:
        res = minimize(objective, x0, jac=gradient, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "ineq", "fun": touching}],
                       options={"maxiter": 300, "ftol": 1e-12})
        x = np.clip(res.x, lows, highs)
        if env.distance(x[None])[0] > radius * (1 + 1e-6):
            continue
        d = float(np.linalg.norm(x - start))
        if best is None or d < best.distance:
            best = ShortestPath(posture=x, distance=d)
    if best is None:
        raise ValueError("no posture touching the target was found: is it within reach?")
    return best


def straight_line_oracle(env: Environment, goal_posture: np.ndarray, action: ActionConfig,
                         trials: int = 200, limit: int = 1000, seed: int = 7) -> dict[str, float]:
    """Walk straight at the nearest touching posture with the learner's movement model (the
    trial's own stepper, with directions instead of a policy and no learning)."""
    streams = NormalStreams([np.random.default_rng([seed, i]) for i in range(trials)], env.dims)
    start = np.tile(np.asarray(env.start, dtype=float), (trials, 1))
    hand, distance, _ = env.measure(start, env.hand(start))
    walk = TrialStepper(None, None, streams, action, LearningConfig(), RewardConfig(),
                        PathLimitConfig(), env.low, env.high, np.arange(trials), start,
                        distance, np.full(trials, limit, dtype=np.int64))
    steps = np.zeros(trials, dtype=np.int64)
    reached = np.zeros(trials, dtype=bool)
    feasible = getattr(env, "feasible", None)
    no_learning = np.zeros(trials, dtype=bool)
    while walk.learners.size:
        live = walk.learners
        new = walk.retry(walk.propose_along(goal_posture - walk.state), feasible)
        new_hand, new_distance, touched = env.measure(new, hand)
        _, done = walk.observe(new, new_distance, touched, learning_now=no_learning[live])
        hand = new_hand
        steps[live] = walk.steps
        reached[live] |= touched
        walk.compact(~done)
        hand = hand[~done]
    ok = steps[reached]
    return {
        "mean_steps": float(ok.mean()) if ok.size else float("nan"),
        "sd_steps": float(ok.std()) if ok.size else float("nan"),
        "success_rate": float(reached.mean()),
    }


def nearest_touching_posture_joints(env: Any, starts: int = 24, samples: int = 6000,
                                    seed: int = 12345) -> ShortestPath:
    """:func:`nearest_touching_posture` for a robot arm, searched over its solved joints.

    Every joint posture inside the limits is feasible, and the hand and the parameters are
    smooth functions of the joints, so SLSQP can search there with the joint limits as bounds:
    min ‖units(q) − start‖ subject to the TCP touching the target and units(q) inside the box.
    The distance is a lower bound when the straight line in parameter space leaves the
    feasible set on the way.
    """
    from scipy.optimize import minimize

    kin = env.kinematics
    cfg = env.config
    start = np.asarray(env.start, dtype=float)
    if env.distance(start[None])[0] <= env.radius:
        return ShortestPath(posture=start.copy(), distance=0.0)
    centre = np.radians((np.asarray(cfg.low_deg) + np.asarray(cfg.high_deg)) / 2.0)
    base = env.start_joints.copy()
    lower, upper = kin.lower[:4], kin.upper[:4]

    def posture(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = base.copy()
        q[:4] = np.clip(x, lower, upper)
        state = kin.forward(q, reference=centre)
        return cfg.to_units(np.degrees(state.parameters)), state.tcp_position

    def objective(x: np.ndarray) -> float:
        return float(np.sum((posture(x)[0] - start) ** 2)) / 1e8

    def constraints(x: np.ndarray) -> np.ndarray:
        units, tcp = posture(x)
        touch = (env.radius**2 - float(np.sum((tcp - env.target) ** 2))) * 100.0
        return np.concatenate([[touch], (units - env.low) / 1e4, (env.high - units) / 1e4])

    rng = np.random.default_rng(seed)
    candidates = rng.uniform(lower, upper, size=(samples, 4))
    scored = []
    for x in candidates:
        units, tcp = posture(x)
        if np.all((units >= env.low) & (units <= env.high)):
            scored.append((float(np.linalg.norm(tcp - env.target)) > env.radius * 1.5,
                           float(np.linalg.norm(units - start)), tuple(x)))
    scored.sort()
    best: ShortestPath | None = None
    for _, _, x0 in scored[:starts]:
        res = minimize(objective, np.asarray(x0), method="SLSQP",
                       bounds=list(zip(lower, upper)),
                       constraints=[{"type": "ineq", "fun": constraints}],
                       options={"maxiter": 300, "ftol": 1e-12})
        units, tcp = posture(res.x)
        if (np.linalg.norm(tcp - env.target) > env.radius * (1 + 1e-6)
                or np.any(units < env.low - 1e-6) or np.any(units > env.high + 1e-6)):
            continue
        d = float(np.linalg.norm(units - start))
        if best is None or d < best.distance:
            best = ShortestPath(posture=np.clip(units, env.low, env.high), distance=d)
    if best is None:
        raise ValueError("no posture touching the target was found: is it within reach?")
    return best

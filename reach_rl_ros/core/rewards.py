"""Reward structures A–E and the constraint punishment, vectorised over learners.

Labels follow the paper's results section (and Fig. 6): A touch only, B distance, C distance
plus touch (C1 and C2, Fig. 3's two combinations, and C, an alias of C2; see
:func:`resolve_reward`), D approach-only distance, D_const approach-only with a constant 0.3,
D_away D with punishment for moving away, E differential (relative) approach. The distance
reward's form, r = slope·max(0, 3 − x), is the one Fig. 5's caption values fix
(see docs/DECISIONS.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from reach_rl_ros.config import RewardConfig


def distance_reward(distance: np.ndarray, config: RewardConfig) -> np.ndarray:
    return config.slope * np.maximum(0.0, config.distance_offset - distance)


def resolve_reward(config: RewardConfig, touch_distance: float | None) -> RewardConfig:
    """The reward configuration a learner computes with, ``touch_distance`` the hand–target
    distance at which touching begins (the target radius; None: the environment has none,
    which only C1 needs).

    Fig. 3 shows two combinations of the distance ramp with the touch reward, C1 and C2, and
    the text does not define them (docs/DECISIONS.md, point 6). Our reading, both normalised
    to a maximum of ``touch_reward``: C1, the ramp rises to the touch reward at the target's
    boundary, so the reward is continuous there (slope = touch_reward / (offset − radius));
    C2, the ramp keeps ``slope`` (1/4: 0.65 at the boundary) and touching jumps to the touch
    reward. Both compute as structure C (distance ramp, touch replaces it) with that slope; C
    is C2. Other structures are returned unchanged.
    """
    if config.structure == "C1":
        if touch_distance is None:
            raise ValueError("reward C1 needs a target radius; this environment has none")
        if config.distance_offset <= touch_distance:
            raise ValueError(f"reward C1 needs distance_offset ({config.distance_offset}) "
                             f"beyond the touch distance ({touch_distance})")
        slope = config.touch_reward / (config.distance_offset - touch_distance)
        return replace(config, structure="C", slope=slope)
    if config.structure == "C2":
        return replace(config, structure="C")
    return config


def step_reward(previous: np.ndarray, current: np.ndarray, touched: np.ndarray,
                start: np.ndarray, config: RewardConfig) -> np.ndarray:
    """Scalar reward per learner for a step from distance ``previous`` to ``current``
    (``config`` after :func:`resolve_reward`, which needs the target's radius)."""
    s = config.structure
    if s in ("C1", "C2"):
        raise ValueError(f"reward {s} needs the target radius: pass resolve_reward(config, "
                         "radius) to step_reward")
    approached = current < previous
    if s == "A":
        r = np.zeros_like(current)
    elif s in ("B", "C"):
        r = distance_reward(current, config)
    elif s == "D":
        r = np.where(approached, distance_reward(current, config), 0.0)
    elif s == "D_const":
        r = np.where(approached, config.constant_reward, 0.0)
    elif s == "D_away":
        away = current > previous + config.away_threshold
        dist = distance_reward(current, config)
        r = np.where(approached, dist, np.where(away, -dist, 0.0))
    elif s == "E":
        relative = (previous - current) / np.maximum(start, 1e-12)
        r = np.clip(config.differential_gain * relative, 0.0, 1.0)
    else:  # guarded by RewardConfig; kept for a clear message if that ever changes
        raise ValueError(f"unknown reward structure {s!r}")
    if s != "B" and config.touch_bonus:
        r = np.where(touched, config.touch_reward, r)
    return r


def constraint_punishment(states: np.ndarray, low: np.ndarray, high: np.ndarray,
                          config: RewardConfig) -> np.ndarray:
    """Per-angle punishment p_j (n, dims): 0 at zone·width from a border, max at the border."""
    if config.punishment_max == 0.0:
        return np.zeros_like(states)
    zone = config.punishment_zone * (high - low)
    border = np.minimum(states - low, high - states)
    # np.minimum(np.maximum(...)) is np.clip without its per-call overhead (hot path)
    return config.punishment_max * np.minimum(np.maximum(1.0 - border / zone, 0.0), 1.0)


def unit_rewards(reward: np.ndarray, punishment: np.ndarray, config: RewardConfig) -> np.ndarray:
    """The reward each angle's learning unit sees (n, dims), after the constraint punishment."""
    if config.punishment_mode == "per_angle":
        return reward[:, None] - punishment
    return (reward - punishment.max(axis=1))[:, None] + np.zeros_like(punishment)


def punished_rewards(reward: np.ndarray, states: np.ndarray, low: np.ndarray, high: np.ndarray,
                     config: RewardConfig, extra: np.ndarray | None = None) -> np.ndarray:
    """The reward each angle's unit learns from (n, dims): the step reward minus the
    constraint punishment at the new posture, or an environment's own punishment ``extra``
    (n,) (such as a robot's joint-limit proximity) where that is larger."""
    punishment = constraint_punishment(states, low, high, config)
    if extra is not None:
        punishment = np.maximum(punishment, extra[:, None])
    return unit_rewards(reward, punishment, config)

"""Reward structures A–E and the constraint punishment, vectorised over learners.

Labels follow the paper's results section (and Fig. 6): A touch only, B distance, C distance
plus touch, D approach-only distance, D_const approach-only with a constant 0.3, D_away D with
punishment for moving away, E differential (relative) approach. The distance reward's form,
r = slope·max(0, 3 − x), is the one Fig. 5's caption values fix (see docs/DECISIONS.md).
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config import RewardConfig


def distance_reward(distance: np.ndarray, config: RewardConfig) -> np.ndarray:
    return config.slope * np.maximum(0.0, config.distance_offset - distance)


def step_reward(previous: np.ndarray, current: np.ndarray, touched: np.ndarray,
                start: np.ndarray, config: RewardConfig) -> np.ndarray:
    """Scalar reward per learner for a step from distance ``previous`` to ``current``."""
    s = config.structure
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

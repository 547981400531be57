"""The learning rules: eq. 5 (target and update), eq. 7 with the undo of a failed trial, the
coaching rules (eqs. 8 and 9) and the sign flip at the release. Every engine calls these."""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config import ConfigError, PathLimitConfig
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.core.kernels import ActiveSet
from reach_rl_ros.core.qfield import QField


def coach_punishment(teacher_step: np.ndarray, virtual_step: np.ndarray, kind: str,
                     step_length: float) -> np.ndarray:
    """p per direction (dims,), in step lengths: the norm of the difference for all
    directions (euclidean) or each direction's own absolute difference (directional)."""
    diff = (np.asarray(teacher_step) - np.asarray(virtual_step)) / step_length
    if kind == "euclidean":
        return np.full(diff.shape[-1], float(np.linalg.norm(diff)))
    if kind != "directional":
        raise ConfigError(f"unknown punishment kind {kind!r}; known: euclidean, directional")
    return np.abs(diff)


def flip_negative(weights: np.ndarray) -> np.ndarray:
    """The report's switch from coached to free learning: per kernel and direction with a
    negative weight, (θ_i, θ_d) → (−θ_d, −θ_i). Δ = θ_i − θ_d, and so the policy, is kept."""
    w = np.array(weights, dtype=float, copy=True)
    negative = (w < 0).any(axis=-1)
    increase, decrease = w[..., 0].copy(), w[..., 1].copy()
    w[..., 0] = np.where(negative, -decrease, increase)
    w[..., 1] = np.where(negative, -increase, decrease)
    return w


def coach_update(q: QField, active: ActiveSet, new_active: ActiveSet, teacher_step: np.ndarray,
                 virtual_step: np.ndarray, rule: CoachRule, step_length: float,
                 learning_rate: float) -> None:
    """One coached update of learner 0 (eqs. 8, 9): the units along the punished directions
    move toward −p (+ γ·Q(s′) of the same units with the recurrence).

    ``teacher_step`` and ``virtual_step`` are the final (smoothed) steps, shape (1, dims).
    """
    dims = virtual_step.shape[-1]
    p = coach_punishment(teacher_step[0], virtual_step[0], rule.punishment_kind,
                         step_length)[None]
    driving = virtual_step if rule.punish_units == "virtual" else teacher_step
    columns = 2 * np.arange(dims) + (driving < 0)
    targets = -p
    if rule.variant != "no_recurrence" and rule.discount > 0.0:
        q_next = np.take_along_axis(q.q_values(new_active).reshape(1, -1), columns, axis=1)
        targets = targets + rule.discount * q_next
    q.update(active, columns, targets, learning_rate)


def next_path_limit(limit: int, reached: bool, steps: int, config: PathLimitConfig) -> int:
    """Eq. 7: l(n+1) = 2.5·k(n) after a success, l(n) + 20 after a failure (or a fixed one)."""
    if config.fixed:
        return config.initial
    if reached:
        return max(1, int(np.ceil(config.success_factor * steps)))
    return limit + config.failure_increment

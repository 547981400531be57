"""The learning rules: eq. 5 (target and update), eq. 7 with the undo of a failed trial, the
coaching rules (eqs. 8 and 9) and the sign flip at the release. Every engine calls these."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from reach_rl_ros.config import ConfigError, LearningConfig, PathLimitConfig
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


@functools.cache
def increase_columns(dims: int) -> np.ndarray:
    """The Q field's "increase" column of each angle (2j); "decrease" is 2j + 1."""
    columns = 2 * np.arange(dims)
    columns.flags.writeable = False
    return columns


def eq5_targets(r_units: np.ndarray, decrease: np.ndarray, q_next_state: Callable[[], np.ndarray],
                touched: np.ndarray, config: LearningConfig) -> np.ndarray:
    """The target of eq. 5 per unit (n, dims): r_j + γ·Q_j(s′, a_j) of the unit that drove
    each angle (``decrease`` picks it), with Q(s′) = 0 after a touch unless
    ``bootstrap_at_touch``.

    ``q_next_state()`` gives Q(s′) as (n, 2·dims); it is only called when needed: with γ = 0
    the target r + 0·Q(s′) is r itself, bit for bit, unless r is −0 (then the sign of Q(s′)
    decides the zero's sign).
    """
    discount = config.discount
    if discount == 0.0 and not np.count_nonzero((r_units == 0.0) & np.signbit(r_units)):
        return r_units
    q_new = q_next_state()
    q_next = np.where(decrease, q_new[:, 1::2], q_new[:, 0::2])
    if not config.bootstrap_at_touch:
        q_next[touched] = 0.0
    return r_units + discount * q_next


def eq5_update(q_field: QField, active: ActiveSet, q: np.ndarray, executed: np.ndarray,
               r_units: np.ndarray, q_next_state: Callable[[], np.ndarray], touched: np.ndarray,
               config: LearningConfig, rows_learning: np.ndarray | None = None) -> None:
    """Eq. 5 for the kernels active in s, on the unit along each executed direction:
    θ ← θ + μ(target − θ), or μ(target − Q(s, a)) with the ``mean`` update rule.

    ``q`` is Q(s) (n, 2·dims) as the step was chosen; ``rows_learning`` (n,) masks rows that
    do not learn on this step (None: all learn).
    """
    decrease = executed < 0  # the unit that drove each angle
    columns = increase_columns(executed.shape[1]) + decrease
    targets = eq5_targets(r_units, decrease, q_next_state, touched, config)
    reference = (np.where(decrease, q[:, 1::2], q[:, 0::2]) if config.update_rule == "mean"
                 else None)
    q_field.update(active, columns, targets, config.learning_rate, reference, rows_learning)


def end_trial(q_field: QField, learner: int, reached: bool, learned: bool, steps: int,
              limit: int, config: PathLimitConfig) -> int:
    """The end of an ordinary trial: its learning is kept after a success (or always, without
    ``undo_failed``) and undone after a failure (but for the lowered weights, with
    ``undo_keeps_decreases``); returns the next limit (eq. 7)."""
    if learned:
        if reached or not config.undo_failed:
            q_field.commit(learner)
        else:
            q_field.rollback(learner, config.undo_keeps_decreases)
    return next_path_limit(limit, reached, steps, config)

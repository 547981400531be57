"""Coaching (the report): a frozen teacher leads the arm; the learner learns from the
difference between its own "virtual" step and the teacher's (efferent copy).

One repeat of the report's protocol:

1. the **teacher** — an agent trained by the ordinary learning on the same task — is frozen;
2. **coaching phase** (``coached_trials``): every step is the teacher's (its policy, smoothing,
   noise, retry); the learner forms its virtual step the same way from its own Q values
   (smoothed with its own previous virtual step, no noise: it is not executed) and is
   punished by the difference of the two final steps (in step lengths):
   ``euclidean`` eq. 8 with p = ‖Δᵗ − Δˡ‖, ``directional`` eq. 8 with p_j = |Δᵗ_j − Δˡ_j| per
   direction, ``no_recurrence`` eq. 9 (target −p, no γ·Q(s′)); the units along the learner's
   virtual directions learn (``punish_units``); no goal reward;
3. at the **release**, negative weights are turned positive by swapping each kernel's
   increase/decrease weights and changing their sign (which leaves Δ, and so the policy, as it
   was: SEED_NOTES point 8);
4. **coach-free phase** (``free_trials``) with the ordinary rule, by the learner's reward
   (``coaching.release_reward``: e.g. touch only, while the teacher learned with the
   experiment's reward).

``none`` skips 2 and 3: the same learner (same seed) learns alone, the baseline.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach_rl_ros.config import BackendConfig, ExperimentConfig, RewardConfig
from reach_rl_ros.config.coaching import COACH_VARIANTS, CoachingConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.core.learning import coach_punishment, flip_negative
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.experiments.backends import run_calls
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.records import TrialResult

VARIANTS = COACH_VARIANTS
"""The report's three coaching rules; ``none`` is the baseline without a coach."""
punishment = coach_punishment
"""p of eqs. 8 and 9 (kept under the report's word)."""
__all__ = ["VARIANTS", "CoachingConfig", "coached_trial", "flip_negative", "punishment",
           "run_coach_experiment", "run_repeat", "summarise_coaching"]
RUN_OF = 3
"""Convergence: the first coach-free trial that starts a run of this many successes."""


def coaching_defaults(env: str) -> ExperimentConfig:
    """The setup ``reach-rl coach-experiment --env env`` runs: the arena's, or the 4-D arm's
    experiment defaults (the one learner of experiments, nodes and coaching:
    :data:`~reach_rl_ros.config.presets.FAITHFUL_LEARNER`)."""
    if env == "arena2d":
        return arena_defaults()
    return ExperimentConfig(env=env)


def arena_defaults() -> ExperimentConfig:
    """The report's arena setup: 500 gaussian kernels (σ 283, A 2.5), step 400, c = 0.9,
    7 % noise, trials of at most 300 steps; reward D + constraint punishment 35 for the
    ordinary learning (the report does not say which reward the teacher learned with).
    μ and γ are the experiment defaults' (the report gives neither)."""
    return ExperimentConfig(env="arena2d").with_overrides({
        "kernels.count": 500, "kernels.activation": "gaussian", "kernels.sigma": 283.0,
        "kernels.amplitude": 2.5, "action.step_length": 400.0, "action.smoothing": 0.9,
        "path_limit.initial": 300, "path_limit.fixed": True})


def _agent(config: ExperimentConfig, env: Environment, seed: Any,
           reward: RewardConfig | None = None) -> ReachingAgent:
    """An agent of ``config`` that learns by ``reward`` (None: the config's)."""
    return ReachingAgent(seed, env.dims, config.kernels, config.action, config.learning,
                         config.reward if reward is None else reward, config.path_limit,
                         env.low, env.high, touch_distance=getattr(env, "radius", None))


def coached_trial(teacher: ReachingAgent, learner: ReachingAgent, env: Environment,
                  variant: str, coaching: CoachingConfig) -> TrialResult:
    """One trial led by the teacher (frozen); the learner follows each of its steps and
    learns from its virtual steps (eqs. 8, 9). Returns the teacher's trial."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown coaching variant {variant!r}; known: {', '.join(VARIANTS)}")
    start = np.asarray(env.start, dtype=float)[None]
    _, distance, _ = env.measure(start, env.hand(start))
    learner.begin_trial(start[0], float(distance[0]), phase="coached",
                        coach=coaching.rule(variant))
    [result] = run_trials(teacher, env, 1, learn=np.zeros(1, dtype=bool), phase="coached",
                          watcher=learner.follow)
    learner.end_trial(result.reached)  # coached learning is never undone
    return result


def run_repeat(config: ExperimentConfig, coaching: CoachingConfig, repeat: int,
               variants: tuple[str, ...], keep_weights: bool = False) -> dict[str, Any]:
    """One repeat: train the teacher, then each variant with a fresh learner of the same seed.

    The teacher and every variant's learner get their own seeds derived from
    ``(protocol.seed, repeat)``, so variants of a repeat are paired (same teacher, same learner
    layout and stream).
    """
    from reach_rl_ros.experiments.protocol import make_env

    env = make_env(config)
    base = (config.protocol.seed, repeat)
    teacher = _agent(config, env, (*base, 1))
    teacher_results = run_trials(teacher, env, coaching.teacher_trials)
    out: dict[str, Any] = {"repeat": repeat, "teacher": [_row(r) for r in teacher_results],
                           "variants": {}}
    weights: dict[str, Any] = {"teacher": (teacher.layout.centers, teacher.weights())}
    for variant in variants:
        learner = _agent(config, env, (*base, 2), coaching.learner_reward(config.reward))
        coached = []
        if variant != "none":
            for _ in range(coaching.coached_trials):
                coached.append(coached_trial(teacher, learner, env, variant, coaching))
            weights[f"{variant}/coached"] = (learner.layout.centers, learner.weights())
            if coaching.flip_at_release:
                learner.q.set_learner_weights(0, flip_negative(learner.weights()))
        free = run_trials(learner, env, coaching.free_trials)
        weights[f"{variant}/free"] = (learner.layout.centers, learner.weights())
        out["variants"][variant] = {"coached": [_row(r) for r in coached],
                                    "free": [_row(r) for r in free]}
    if keep_weights:
        out["weights"] = weights
    return out


def expected_deltas(centers: np.ndarray, weights: np.ndarray, states: np.ndarray,
                    kernels: Any) -> tuple[np.ndarray, np.ndarray]:
    """Δ of a gaussian-kernel policy at ``states`` (n, dims), averaged over the activation
    (each kernel weighted by its firing probability), and whether any kernel with a
    non-zero weight is likely to fire there (False: an undeveloped place)."""
    d2 = ((states[:, None, :] - centers[None, :, :]) ** 2).sum(axis=-1)
    p = np.minimum(1.0, kernels.amplitude * np.exp(-d2 / (2 * kernels.sigma**2)))
    delta = weights[..., 0] - weights[..., 1]  # (K, dims)
    norm = np.maximum(p.sum(axis=1, keepdims=True), 1e-12)
    field = (p @ delta) / norm
    developed = (p[:, np.abs(delta).sum(axis=1) > 0] > 0.05).any(axis=1)
    return field, developed


def _row(result: TrialResult) -> dict[str, Any]:
    return {"steps": result.steps, "reached": result.reached}


def convergence_trial(reached: list[bool], run: int = RUN_OF) -> int:
    """The first trial (1-based) that starts ``run`` successes in a row; len + 1 if none."""
    for i in range(len(reached) - run + 1):
        if all(reached[i:i + run]):
            return i + 1
    return len(reached) + 1


def summarise_coaching(repeats: list[dict[str, Any]], variants: tuple[str, ...],
                       optimal_steps: float) -> dict[str, Any]:
    summary: dict[str, Any] = {}
    for variant in variants:
        free = [r["variants"][variant]["free"] for r in repeats]
        reached = np.array([[t["reached"] for t in f] for f in free], dtype=bool)
        steps = np.array([[t["steps"] for t in f] for f in free], dtype=float)
        conv = np.array([convergence_trial(list(row)) for row in reached], dtype=float)
        ok = steps[reached]
        summary[variant] = {
            "repeats": len(free),
            "convergence_trial_median": float(np.median(conv)),
            "convergence_trial_mean": float(conv.mean()),
            "convergence_trial_quartiles": [float(np.percentile(conv, 25)),
                                            float(np.percentile(conv, 75))],
            "never_converged": int(np.sum(conv > reached.shape[1])),
            "converged_within_2": float(np.mean(conv <= 2)),
            "success_rate_after_release": float(reached.mean()),
            "first_release_trial_success": float(reached[:, 0].mean()),
            "steps_after_release_mean": float(ok.mean()) if ok.size else float("nan"),
            "steps_after_release_sd": float(ok.std()) if ok.size else float("nan"),
            "steps_over_optimal": (float(ok.mean()) / optimal_steps if ok.size
                                   else float("nan")),
            "median_steps_per_trial": [float(np.median(col)) for col in steps.T],
            "success_per_trial": [float(col.mean()) for col in reached.T],
        }
    teacher = np.array([[t["reached"] for t in r["teacher"][-10:]] for r in repeats])
    teacher_steps = np.array([[t["steps"] for t in r["teacher"][-10:]] for r in repeats],
                             dtype=float)
    summary["teacher"] = {"success_last_10": float(teacher.mean()),
                          "steps_last_10_mean": float(teacher_steps[teacher].mean())
                          if teacher.any() else float("nan")}
    summary["optimal_steps"] = optimal_steps
    return summary


def run_coach_experiment(config: ExperimentConfig, coaching: CoachingConfig,
                         variants: tuple[str, ...], jobs: int = 1,
                         progress: Any = None,
                         backend: BackendConfig | None = None) -> dict[str, Any]:
    """Every repeat of the coaching protocol on ``jobs`` processes (or ``backend``: a pool,
    or one Ray task per repeat), with the summary; the same runs on every backend."""
    from reach_rl_ros.experiments.protocol import shortest_path_for

    for v in variants:
        if v not in (*VARIANTS, "none"):
            raise ConfigError(f"unknown variant {v!r}; known: {', '.join((*VARIANTS, 'none'))}")
    optimal = shortest_path_for(config).steps(config.action.step_length)
    backend = BackendConfig(jobs=max(1, jobs)) if backend is None else backend
    rows = run_calls(run_repeat, [(config, coaching, i, variants)
                                  for i in range(config.protocol.repeats)], backend, progress)
    return {"schema": "reach_rl_ros.coach_experiment/1", "config": config.to_dict(),
            "coaching": coaching.to_dict(), "variants": list(variants),
            "runs": rows, "summary": summarise_coaching(rows, variants, optimal)}

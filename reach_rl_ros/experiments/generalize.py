"""``reach-rl generalize``: learn some targets, then reach targets never trained on.

One run (a seed): draw training and held-out targets from the seed over the reachable
workspace (the hand of postures drawn uniformly from the kernel box that the arm realises);
learn each training target for ``trials_per_target`` trials on one
:class:`~reach_rl_ros.learners.target_field.TargetField`; then, for each held-out target,
start from the field (its learning is not kept, so held-out targets do not teach each
other) and run ``test_trials`` trials, the first of which is the one the goal is about. The
per-target learner (the paper's, from zero) meets the same held-out targets with the same
random streams, as the comparison. Where there is a coach (ARMAR-III's natural-posture
coach), it also leads first trials, handing over to the learner where it cannot get further
(:func:`~reach_rl_ros.learners.led_trial.led_trial`): of a learner from zero
(``coached_from_zero``), of the field's slice (``field_coached``), and of the field's slice
only where the field's familiarity with the target is low (``field_coached_where_unknown``).
The field's own memory of the postures it visited in training leads first trials the same
way (``field_remembered``, :mod:`~reach_rl_ros.learners.posture_memory`): straight to the
posture it plans or remembers nearest the start that touches the target, where it knows one;
where it knows the joint limits (memory_feasibility) its lead slides along them, and it
leads on after a refused step (``LEAD_SLIDES``, ``LEAD_REFUSALS``).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections.abc import Callable
from typing import Any

import numpy as np

from reach_rl_ros.config import BackendConfig, ExperimentConfig, GeneralizeConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerCoachingConfig
from reach_rl_ros.core.kernels import KernelLayout
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.experiments.backends import Progress, run_calls
from reach_rl_ros.experiments.optimal import (
    nearest_touching_posture,
    nearest_touching_posture_joints,
)
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.led_trial import Lead, coach_lead, led_trial
from reach_rl_ros.learners.posture_memory import LEAD_REFUSALS, LEAD_SLIDES, PostureMemory
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.learners.target_field import SlicedAgent, TargetBox, TargetField
from reach_rl_ros.robot.natural_teacher import NaturalPostureTeacher

BOX_SAMPLES = 4096
"""Postures drawn (from a fixed stream) to find the box of reachable targets."""
TRAIN_STREAM, FIELD_STREAM, TEST_STREAM, TEST_SEED_OFFSET = 7, 8, 9, 100_000
NEIGHBOUR_LAYOUT_SEED, NEIGHBOUR_SEED_OFFSET = 200_000, 300_000
"""Agent seeds (after the run's seed) of the neighbour learners' shared layout and of each
training target's neighbour learner."""
"""Spawn keys of the seed's streams: the held-out targets have their own, so that they are
the same however many training targets a run has (and with none: the coach alone)."""
COACHING = LearnerCoachingConfig()
"""The learner node's coached mode at its defaults: the rule a coached first trial learns by
and the sign flip where the learner takes over."""
COACHED = ("coached_from_zero", "field_coached", "field_coached_where_unknown")
"""The conditions whose first trial the coach leads (where there is one)."""
FAMILIARITY_BINS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
"""Edges of the familiarity bins the field's first trials are summarised in (the last bin
holds 1.0)."""
THRESHOLDS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.01)
"""coach_below_familiarity values the summary compares (0: the field alone; 1.01: always
coached)."""


def aim(env: Environment, target: np.ndarray) -> None:
    """Point the environment at another target (its measurements read ``target``; the
    posture caches of the robot arm stay valid, which a new environment would lose)."""
    env.target = np.asarray(target, dtype=float).copy()  # type: ignore[attr-defined]


def seed_stream(seed: int, key: int) -> np.random.Generator:
    """The seed's stream ``key`` (:data:`TRAIN_STREAM`, ...): public so that a peer (the SAC +
    HER bench) meets the very targets a run of this seed draws."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


def held_out_targets(env: Environment, gen: GeneralizeConfig, seed: int) -> np.ndarray:
    """The seed's held-out targets (test_targets, 3): from their own stream, so the same
    whatever the training does."""
    return reachable_hands(env, gen.test_targets, seed_stream(seed, TEST_STREAM),
                           gen.min_start_distance)


def reachable_hands(env: Environment, count: int, rng: np.random.Generator,
                    min_start_distance: float = 0.0) -> np.ndarray:
    """``count`` hand positions (metres) of postures drawn uniformly from the kernel box that
    the arm realises (inside its joint limits), at least ``min_start_distance`` from the
    hand at the start and not touched by it (beyond the target radius)."""
    feasible = getattr(env, "feasible", None)
    start_hand = env.hand(np.asarray(env.start, dtype=float)[None])[0]
    found: list[np.ndarray] = []
    for _ in range(10_000):
        postures = rng.uniform(env.low, env.high, size=(64, env.dims))
        if feasible is not None:
            postures = postures[feasible(postures)]
        if not postures.size:
            continue
        hands = env.hand(postures)
        away = np.linalg.norm(hands - start_hand, axis=1)
        far = (away >= min_start_distance) & (away > getattr(env, "radius", 0.0))
        found.extend(hands[far])
        if len(found) >= count:
            return np.array(found[:count])
    raise ValueError(f"found only {len(found)} of {count} reachable targets")


def target_box(env: Environment) -> TargetBox:
    """The box around the reachable targets (from a fixed stream: the same for every seed)."""
    hands = reachable_hands(env, BOX_SAMPLES, np.random.default_rng(0))
    low, high = hands.min(axis=0), hands.max(axis=0)
    margin = 0.02 * (high - low)
    return TargetBox(low - margin, high + margin)


def optimal_steps(env: Environment, config: ExperimentConfig) -> float:
    """The shortest path to the current target, in steps (lower-cost search for the robot
    arm: 6 SLSQP starts from 1500 samples give its default target's 7.8975 steps too)."""
    if config.env == "armar3":
        path = nearest_touching_posture_joints(env, starts=6, samples=1500)
    else:
        path = nearest_touching_posture(env, env.target, env.radius)  # type: ignore[attr-defined]
    return path.steps(config.action.step_length)


def natural_coach(config: ExperimentConfig, gen: GeneralizeConfig, env: Environment,
                  target: np.ndarray) -> Lead | None:
    """The natural-posture coach's lead toward ``target`` (the learner's step length), or
    None where there is no such coach (it is ARMAR-III's: the human regression on the
    robot's shoulder frame)."""
    if config.env != "armar3":
        return None
    teacher = NaturalPostureTeacher(CoachNodeConfig(step_length=config.action.step_length))
    return coach_lead(teacher, target, env, gen.coach_arrived * config.action.step_length)


def coach_alone(env: Environment, config: ExperimentConfig, gen: GeneralizeConfig,
                target: np.ndarray) -> TrialResult | None:
    """The natural-posture coach leading the arm on its own, as a trial: its straight steps
    (no learner, no noise) from the start until the hand touches the target, the coach cannot
    get further (:func:`~reach_rl_ros.learners.led_trial.coach_lead`) or the path-length
    limit runs out. None where there is no such coach."""
    aim(env, target)
    lead = natural_coach(config, gen, env, target)
    if lead is None:
        return None
    limit = config.path_limit.initial
    state = np.asarray(env.start, dtype=float)
    hand = env.hand(state[None])[0]
    steps, reached = 0, False
    while steps < limit:
        move = lead(state)
        if move is None:
            break
        new = state + move
        hands, _, touched = env.measure(new[None], hand[None])
        state, hand, steps = new, hands[0], steps + 1
        if touched[0]:
            reached = True
            break
    return TrialResult(trial=1, phase="coach", steps=steps, reached=reached,
                       path_limit=limit, retries=0, returns=0.0)


def coached_rows(agent: ReachingAgent, env: Environment, lead: Lead, trials: int,
                 optimal: float, refusals: int = 0) -> dict[str, Any]:
    """``trials`` trials of ``agent``: the first led by the coach (the learner taking over
    where it cannot get further, or after more than ``refusals`` refused led steps), the
    others alone; the rows, and how far the coach led."""
    first = led_trial(agent, env, lead, COACHING.coach_rule, COACHING.flip_at_release,
                      COACHING.max_steps, refusals=refusals)
    rest = run_trials(agent, env, trials - 1) if trials > 1 else []
    return {**_rows([first.result, *rest], optimal), "first_coached_steps": first.coached_steps,
            "first_handed_over": first.handed_over}


def agent_kwargs(config: ExperimentConfig, env: Environment) -> dict[str, Any]:
    """The keyword arguments every learner of a run is built with (the run's learner, on
    ``env``'s box and target radius), so that a script retracing the training builds the
    same ones."""
    return {"action": config.action, "learning": config.learning, "reward": config.reward,
            "path_limit": config.path_limit, "low": env.low, "high": env.high,
            "touch_distance": getattr(env, "radius", None), "engine": config.protocol.engine}


def _rows(results: list[TrialResult], optimal: float) -> dict[str, Any]:
    first = results[0]
    return {"first_reached": bool(first.reached), "first_steps": int(first.steps),
            "first_over_optimal": first.steps / optimal if optimal > 0 else float("nan"),
            "reached": [bool(r.reached) for r in results],
            "steps": [int(r.steps) for r in results]}


def run_seed(config: ExperimentConfig, gen: GeneralizeConfig, seed: int,
             box: TargetBox | None = None) -> dict[str, Any]:
    """One run of the protocol (see the module doc): the held-out targets' rows. ``box``:
    :func:`target_box` of the environment, if known (it is the same for every seed, and on
    the robot arm it costs thousands of inverse kinematics solves)."""
    env = make_env(config)
    box = target_box(env) if box is None else box
    train = (reachable_hands(env, gen.train_targets, seed_stream(seed, TRAIN_STREAM),
                             gen.min_start_distance)
             if gen.train_targets else np.zeros((0, 3)))
    test = held_out_targets(env, gen, seed)
    field = TargetField(gen.field, env.dims, box, seed_stream(seed, FIELD_STREAM))
    kwargs = agent_kwargs(config, env)
    memory = posture_memory(config, gen, env, box)

    def remember(_step: np.ndarray, posture: np.ndarray, _distance: float,
                 _touched: bool) -> None:
        memory.observe(posture[None], env.hand(posture[None]))

    train_trials = train_steps = 0
    for i, target in enumerate(train):
        aim(env, target)
        sliced = field.agent_for(target, (seed, i), **kwargs)
        trained = run_trials(sliced.agent, env, gen.trials_per_target, watcher=remember)
        train_trials += len(trained)
        train_steps += sum(int(r.steps) for r in trained)
        field.keep(sliced)
    neighbours = (trained_neighbours(config, gen, env, seed, train)
                  if gen.nearest_trained and len(train) else None)
    rows = []
    for j, target in enumerate(test):
        aim(env, target)
        optimal = optimal_steps(env, config)
        agent_seed = (seed, TEST_SEED_OFFSET + j)
        sliced = field.agent_for(target, agent_seed, **kwargs)
        fresh = ReachingAgent(agent_seed, env.dims, config.kernels, **kwargs)
        row = {"target": target.tolist(), "optimal_steps": optimal,
               "field_kernels": int(sliced.ids.size),
               "familiarity": field.familiarity(target, np.asarray(env.start, dtype=float)),
               "slice_familiarity": field.familiarity(target),
               "field": _rows(run_trials(sliced.agent, env, gen.test_trials), optimal),
               "per_target": _rows(run_trials(fresh, env, gen.test_trials), optimal)}
        if neighbours is not None:
            layout, weights = neighbours
            nearest = int(np.argmin(np.linalg.norm(train - target, axis=1)))
            transfer = ReachingAgent(agent_seed, env.dims, config.kernels, layout=layout,
                                     **kwargs)
            transfer.q.set_learner_weights(0, weights[nearest])
            row["nearest_trained"] = {**_rows(run_trials(transfer, env, gen.test_trials),
                                              optimal), "nearest": nearest}
        row["field_remembered"] = remembered_rows(
            row, memory, functools.partial(field.agent_for, target, agent_seed, **kwargs), env,
            config, gen, optimal)
        coach = coach_alone(env, config, gen, target)
        lead = natural_coach(config, gen, env, target)
        if coach is not None and lead is not None:
            row["coach_alone"] = _rows([coach], optimal)
            fresh = ReachingAgent(agent_seed, env.dims, config.kernels, **kwargs)
            row["coached_from_zero"] = coached_rows(fresh, env, lead, gen.test_trials, optimal)
            coached = field.agent_for(target, agent_seed, **kwargs).agent
            row["field_coached"] = coached_rows(coached, env, lead, gen.test_trials, optimal)
            row["field_coached_where_unknown"] = where_unknown(row,
                                                               gen.coach_below_familiarity)
            row["remembered_else_coached"] = remembered_else_coached(row)
        rows.append(row)
    return {"seed": seed, "train_targets": train.tolist(), "train_trials": train_trials,
            "train_steps": train_steps, "memory_bytes": field.memory_bytes,
            "posture_memory_bytes": memory.memory_bytes,
            "remembered_cells": memory.remembered, "test": rows}


def remembered_rows(row: dict[str, Any], memory: PostureMemory,
                    slice_agent: Callable[[], SlicedAgent], env: Environment,
                    config: ExperimentConfig, gen: GeneralizeConfig,
                    optimal: float) -> dict[str, Any]:
    """field_remembered on a held-out target: where the memory knows a posture that touched
    it, the field's slice (``slice_agent()``, built only then) led there in its first trial;
    elsewhere the field's own trials (``row["field"]``, from the same slice and stream: the
    very run of a learner whose memory knows nothing, as the node's)."""
    target = np.asarray(env.target, dtype=float)  # type: ignore[attr-defined]
    if not memory.knows(target):
        return {**row["field"], "first_coached_steps": 0, "first_handed_over": False,
                "remembered": False}
    first, *then = memory.ways(target)
    lead = coach_lead(first, target, env, gen.coach_arrived * config.action.step_length, then,
                      slides=LEAD_SLIDES if memory.feasible is not None else 0)
    return {**coached_rows(slice_agent().agent, env, lead, gen.test_trials, optimal,
                           LEAD_REFUSALS),
            "remembered": True, "touched_before": memory.touching(target) is not None,
            "ways": 1 + len(then)}


def posture_memory(config: ExperimentConfig, gen: GeneralizeConfig, env: Environment,
                   box: TargetBox) -> PostureMemory:
    """An empty memory of postures over the target box, nearest to the start counting, that
    holds the start posture already."""
    start = np.asarray(env.start, dtype=float)
    radius = float(env.radius)  # type: ignore[attr-defined]
    memory = PostureMemory(box.low, box.high, gen.memory_cell * radius, env.dims, start, radius,
                           gen.memory_touch_share, config.action.step_length,
                           plan_within=(env.low, env.high) if gen.memory_plans else None,
                           feasible=(getattr(env, "feasible", None) if gen.memory_feasibility
                                     else None))
    memory.observe(start[None], env.hand(start[None]))
    return memory


def trained_neighbours(config: ExperimentConfig, gen: GeneralizeConfig, env: Environment,
                       seed: int, train: np.ndarray) -> tuple[KernelLayout, np.ndarray]:
    """The second candidate's training: the paper's learner on each training target in turn,
    ``trials_per_target`` trials, all on one layout (so that weights carry over); returns the
    layout and each one's learned weights (training targets, kernels, dims, 2)."""
    kwargs = agent_kwargs(config, env)
    layout = ReachingAgent((seed, NEIGHBOUR_LAYOUT_SEED), env.dims, config.kernels,
                           **kwargs).layout
    weights = []
    for i, target in enumerate(train):
        aim(env, target)
        agent = ReachingAgent((seed, NEIGHBOUR_SEED_OFFSET + i), env.dims, config.kernels,
                              layout=layout, **kwargs)
        run_trials(agent, env, gen.trials_per_target)
        weights.append(agent.q.committed_weights(0))
    return layout, np.array(weights)


def where_unknown(row: dict[str, Any], threshold: float) -> dict[str, Any]:
    """field_coached_where_unknown on a held-out target: the coached field's trials where
    the field's familiarity with it is below ``threshold`` (the learner node's: the share of
    the kernels at the start posture and the target that hold learning), else the field's
    alone (both are run on every target from the same slice and stream, so either is the
    very run the condition would make)."""
    coached = row["familiarity"] < threshold
    return {**row["field_coached" if coached else "field"], "coached": bool(coached)}


def remembered_else_coached(row: dict[str, Any]) -> dict[str, Any]:
    """The learner node's target_mode field in coached mode on a held-out target: the
    memory leads where it knows a touching posture (field_remembered), else the coach where
    the field does not know the way (field_coached_where_unknown); each is run from the same
    slice and stream, so either is the very run the node's rule would make."""
    led = row["field_remembered"]
    return {**(led if led["remembered"] else row["field_coached_where_unknown"]),
            "remembered": bool(led["remembered"])}


def by_familiarity(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """How the field's first trial (alone and coached) goes with its familiarity with the
    held-out target (:data:`FAMILIARITY_BINS`), and field_coached_where_unknown at each of
    :data:`THRESHOLDS`: what the threshold is chosen by."""
    rows = [row for run in runs for row in run["test"]]
    familiarity = np.array([row["familiarity"] for row in rows])
    coach = all("field_coached" in row for row in rows)
    edges = FAMILIARITY_BINS
    bins = []
    for i, (low, high) in enumerate(itertools.pairwise(edges)):
        last = i == len(edges) - 2
        inside = (familiarity >= low) & ((familiarity <= high) if last else (familiarity < high))
        chosen = [row for row, keep in zip(rows, inside) if keep]
        entry: dict[str, Any] = {"low": low, "high": high, "targets": len(chosen)}
        for learner in ("field", "field_coached") if coach else ("field",):
            entry[learner] = _first(chosen, learner)
        bins.append(entry)
    out: dict[str, Any] = {"bins": bins, "familiarity_mean": float(familiarity.mean()),
                           "familiarity_median": float(np.median(familiarity))}
    if coach:
        out["thresholds"] = [{"threshold": t, "coached_share": float(np.mean(familiarity < t)),
                              **_first([{"pick": where_unknown(row, t)} for row in rows],
                                       "pick")} for t in THRESHOLDS]
    return out


def _first(rows: list[dict[str, Any]], learner: str) -> dict[str, Any]:
    """First-trial success and median path over the shortest (over the reached) of
    ``learner`` on ``rows``."""
    if not rows:
        return {"first_trial_success": None, "first_trial_steps_over_optimal_median": None}
    reached = np.array([row[learner]["first_reached"] for row in rows], dtype=bool)
    ratios = np.array([row[learner]["first_over_optimal"] for row in rows])[reached]
    return {"first_trial_success": float(reached.mean()),
            "first_trial_steps_over_optimal_median":
                float(np.median(ratios)) if ratios.size else None}


def summarise(runs: list[dict[str, Any]], learner: str = "field") -> dict[str, Any]:
    """The contract's summary of ``learner`` ("field", "per_target", "coach_alone" or one
    of :data:`COACHED`) over all seeds."""
    rows = [row[learner] for run in runs for row in run["test"]]
    first = np.array([r["first_reached"] for r in rows], dtype=bool)
    ratios = np.array([r["first_over_optimal"] for r in rows])[first]
    every = np.concatenate([r["reached"] for r in rows])
    return {"first_trial_success": float(first.mean()),
            "first_trial_steps_over_optimal": float(ratios.mean()) if ratios.size else None,
            "first_trial_steps_over_optimal_median":
                float(np.median(ratios)) if ratios.size else None,
            "first_trial_within_1_5_optimal": float(np.mean(
                [r["first_reached"] and r["first_over_optimal"] <= 1.5 for r in rows])),
            "test_success": float(every.mean()),
            "held_out_targets": len(rows), "seeds": len(runs),
            **({"first_trial_handed_over": float(np.mean(
                [r["first_handed_over"] for r in rows]))}
               if all("first_handed_over" in r for r in rows) else {}),
            **({"coached_share": float(np.mean([r["coached"] for r in rows]))}
               if all("coached" in r for r in rows) else {}),
            **({"remembered_share": float(np.mean([r["remembered"] for r in rows]))}
               if all("remembered" in r for r in rows) else {})}


def learners(config: ExperimentConfig, gen: GeneralizeConfig) -> tuple[str, ...]:
    """The learners a run of ``config`` and ``gen`` writes a row of for every held-out
    target (the coach's only on the robot arm, nearest_trained only if asked for)."""
    coached = ("coach_alone", *COACHED, "remembered_else_coached") if config.env == "armar3" else ()
    nearest = ("nearest_trained",) if gen.nearest_trained and gen.train_targets else ()
    return ("field", "per_target", "field_remembered", *coached, *nearest)


def run_generalization(config: ExperimentConfig, gen: GeneralizeConfig, seeds: list[int],
                       backend: BackendConfig, progress: Progress | None = None
                       ) -> dict[str, Any]:
    """Every seed's run (on the backend), and the contract's summary: the field's, and the
    per-target learner's beside it."""
    box = target_box(make_env(config))
    runs = run_calls(run_seed, [(config, gen, seed, box) for seed in seeds], backend, progress)
    summary = {**summarise(runs), "train_trials_total": int(runs[0]["train_trials"]),
               "train_steps_mean": float(np.mean([run["train_steps"] for run in runs])),
               "memory_bytes": int(runs[0]["memory_bytes"]),
               "per_target": summarise(runs, "per_target")}
    summary["posture_memory_bytes"] = int(runs[0]["posture_memory_bytes"])
    for learner in learners(config, gen)[2:]:  # after the field's and per_target's own
        if all(learner in row for run in runs for row in run["test"]):
            summary[learner] = summarise(runs, learner)
    summary["by_familiarity"] = by_familiarity(runs)
    return {"summary": summary, "runs": runs,
            "config": {"experiment": config.to_dict(), "generalize": {
                "train_targets": gen.train_targets, "trials_per_target": gen.trials_per_target,
                "nearest_trained": gen.nearest_trained,
                "test_targets": gen.test_targets, "test_trials": gen.test_trials,
                "field_kernels": gen.field.count, "field_diameters": [
                    gen.field.diameter_min, gen.field.diameter_max],
                "min_start_distance": gen.min_start_distance,
                "coach_below_familiarity": gen.coach_below_familiarity,
                "coach_arrived": gen.coach_arrived,
                "memory_cell": gen.memory_cell, "memory_touch_share": gen.memory_touch_share,
                "memory_plans": gen.memory_plans,
                "memory_feasibility": gen.memory_feasibility,
                "coach_rule": dataclasses.asdict(COACHING.coach_rule),
                "flip_at_release": COACHING.flip_at_release}, "seeds": seeds}}

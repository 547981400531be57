"""How short can a never-seen target's first path be? Three reachers that need no Q field.

Issue 17 asks for a first trial on a never-seen target within 1.5 x the shortest path (its
``optimal_steps``: the straight line in the four arm parameters to the nearest touching
posture). The field reaches 98.5 % of them, but only 8 % that short. This script measures
what bounds a learner of either kind, on generalize's own held-out targets (ARMAR-III, the
same seeds and streams), every step through the paper's action pipeline: smoothing (eq. 4),
motor noise and the random retry at a constraint, the first trial's 1000-step limit:

* ``descent``: each step straight down the hand's distance to the target, with the exact
  gradient (finite differences of the kinematics). It is the best a goal-relative greedy
  learner can do: one whose values were the exact one-step approach for every target.
* ``planned``: straight to the exact nearest touching posture (the one ``optimal_steps``
  finds), then down the distance. The best a learner that plans its goal posture can do.
* ``remembered``: straight to the nearest of the postures visited while the field learned its
  20 training targets whose hand touched the new target (within ``--touch-share`` of the
  radius), then down the distance; targets with no such posture are counted apart. A learner
  that remembers where its hand has been, with no model between those places.

The numbers in docs/RESULTS.md ("What bounds the first path") come from

    .venv/bin/python scripts/first_path_ceiling.py --seeds 20 --out results/first_path_ceiling.json
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import ExperimentConfig, GeneralizeConfig
from reach_rl_ros.core.actions import NormalStreams, motor_noise, retry_inside, smooth
from reach_rl_ros.envs.armar3 import Armar3Arm
from reach_rl_ros.experiments import generalize
from reach_rl_ros.experiments.optimal import nearest_touching_posture_joints
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import run_trials
from reach_rl_ros.learners.target_field import TargetField

GRADIENT_STEP = 20.0
"""Kernel units of the finite differences (the step length is 400)."""

Aim = Callable[[np.ndarray], np.ndarray | None]
"""A reacher's goal posture from the current one (None: go down the distance instead)."""


def distance_gradient(env: Armar3Arm, posture: np.ndarray, hand: np.ndarray) -> np.ndarray:
    """The hand's distance to the target, differentiated by the four parameters (forward
    differences, each inside the box)."""
    gradient = np.empty(env.dims)
    base = float(np.linalg.norm(hand - env.target))
    for j in range(env.dims):
        moved = posture.copy()
        moved[j] += GRADIENT_STEP if moved[j] + GRADIENT_STEP <= env.high[j] else -GRADIENT_STEP
        change = float(np.linalg.norm(env.hand(moved[None])[0] - env.target)) - base
        gradient[j] = change / (moved[j] - posture[j])
    return gradient


def first_trial(env: Armar3Arm, config: ExperimentConfig, goal: np.ndarray | None,
                rng: np.random.Generator) -> tuple[bool, int]:
    """One trial from the start: straight toward ``goal`` while it is more than a unit away,
    else down the distance; every step smoothed, noised and retried as the learner's."""
    action = config.action
    streams = NormalStreams([rng], env.dims)
    learner = np.zeros(1, dtype=np.int64)
    state = np.asarray(env.start, dtype=float).copy()
    hand = env.hand(state[None])[0]
    previous = np.zeros(env.dims)
    for step in range(1, config.path_limit.initial + 1):
        if goal is not None and np.linalg.norm(goal - state) > 1.0:
            wanted = goal - state
            length = float(np.linalg.norm(wanted))
            move = wanted if length <= action.step_length else action.step_length * wanted / length
        else:
            goal = None
            downhill = -distance_gradient(env, state, hand)
            move = action.step_length * downhill / max(float(np.linalg.norm(downhill)), 1e-300)
        if step > 1:
            move = smooth(move, previous, action.smoothing)
        move = move + motor_noise(move[None], streams.draw(learner), action)[0]
        reached, _ = retry_inside(state[None], (state + move)[None], env.low, env.high, learner,
                                  streams, action.step_length, action.max_retries, env.feasible)
        hands, _, touched = env.measure(reached, hand[None])
        previous, state, hand = reached[0] - state, reached[0], hands[0]
        if touched[0]:
            return True, step
    return False, config.path_limit.initial


def visited_postures(env: Armar3Arm, config: ExperimentConfig, gen: GeneralizeConfig,
                     seed: int, box: Any) -> tuple[np.ndarray, np.ndarray]:
    """The postures the field visited while learning the seed's training targets (as
    generalize trains it), and the hand at each."""
    field = TargetField(gen.field, env.dims, box, generalize.seed_stream(seed,
                                                                         generalize.FIELD_STREAM))
    kwargs = generalize.agent_kwargs(config, env)
    train = generalize.reachable_hands(env, gen.train_targets,
                                       generalize.seed_stream(seed, generalize.TRAIN_STREAM),
                                       gen.min_start_distance)
    postures: list[np.ndarray] = []

    def watch(_step: np.ndarray, posture: np.ndarray, _distance: float, _touched: bool) -> None:
        postures.append(posture.copy())

    for i, target in enumerate(train):
        generalize.aim(env, target)
        sliced = field.agent_for(target, (seed, i), **kwargs)
        run_trials(sliced.agent, env, gen.trials_per_target, watcher=watch)
        field.keep(sliced)
    visited = np.array(postures)
    return visited, env.hand(visited)


def run_seed(config: ExperimentConfig, gen: GeneralizeConfig, seed: int, box: Any,
             touch_share: float) -> list[dict[str, Any]]:
    env = make_env(config)
    assert isinstance(env, Armar3Arm)
    visited, hands = visited_postures(env, config, gen, seed, box)
    start = np.asarray(env.start, dtype=float)
    rows = []
    for j, target in enumerate(generalize.held_out_targets(env, gen, seed)):
        generalize.aim(env, target)
        nearest = nearest_touching_posture_joints(env, starts=6, samples=1500)
        optimal = nearest.steps(config.action.step_length)
        touching = np.linalg.norm(hands - target, axis=1) <= touch_share * env.radius
        remembered = (visited[touching][np.argmin(np.linalg.norm(visited[touching] - start,
                                                                 axis=1))]
                      if touching.any() else None)
        row: dict[str, Any] = {"target": target.tolist(), "optimal_steps": optimal,
                               "has_remembered": remembered is not None}
        for name, goal in (("descent", None), ("planned", nearest.posture),
                           ("remembered", remembered)):
            if name == "remembered" and goal is None:
                continue
            rng = np.random.default_rng((seed, j))
            reached, steps = first_trial(env, config, goal, rng)
            row[name] = {"reached": reached, "steps": steps, "over_optimal": steps / optimal}
        rows.append(row)
    return rows


def summarise(rows: list[dict[str, Any]], name: str) -> dict[str, Any]:
    met = [row[name] for row in rows if name in row]
    reached = np.array([m["reached"] for m in met], dtype=bool)
    ratios = np.array([m["over_optimal"] for m in met])
    return {"targets": len(met), "share_of_all": len(met) / len(rows),
            "first_trial_reached": float(reached.mean()),
            "median_over_optimal": float(np.median(ratios[reached])) if reached.any() else None,
            "within": {f"{bound:g}": float(np.mean(reached & (ratios <= bound)))
                       for bound in (1.25, 1.5, 2.0)}}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--test-targets", type=int, default=10)
    parser.add_argument("--touch-share", type=float, default=0.6,
                        help="a remembered hand counts as touching within this share of the "
                             "target radius (so that noise on the way rarely spoils it)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    config = ExperimentConfig().with_overrides({"env": "armar3"})
    gen = GeneralizeConfig(test_targets=args.test_targets)
    box = generalize.target_box(make_env(config))
    began = time.monotonic()
    rows: list[dict[str, Any]] = []
    for seed in range(args.seeds):
        rows.extend(run_seed(config, gen, seed, box, args.touch_share))
        print(f"seed {seed} done, {time.monotonic() - began:.0f} s", flush=True)
    summary = {name: summarise(rows, name) for name in ("descent", "planned", "remembered")}
    for name, part in summary.items():
        within = part["within"]
        print(f"{name}: {part['targets']} targets ({100 * part['share_of_all']:.0f} %), first "
              f"trial reached {100 * part['first_trial_reached']:.1f} %, median "
              f"{part['median_over_optimal']:.2f} x the shortest, within 1.25 / 1.5 / 2 x: "
              f"{100 * within['1.25']:.1f} / {100 * within['1.5']:.1f} / "
              f"{100 * within['2']:.1f} %")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"summary": summary, "rows": rows, "seeds": args.seeds,
                                        "touch_share": args.touch_share}, indent=1))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

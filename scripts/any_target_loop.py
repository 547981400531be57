"""The learner node's target_mode field, in-process: targets in turn, first trials counted.

It drives :class:`~reach_rl_ros.node_logic.learner_loop.LearnerLoop` (the learner node's
logic) against the ARMAR-III environment, as ``reach-rl demo --any-target`` does over DDS but
without it: per seed, the default target and then ``--targets - 1`` targets drawn as the demo
draws them (``reach_rl_ros.cli.demo_targets``), ``--trials`` trials each, published one after
the other. Three ways, on the same targets and seeds:

* ``per_target``: the paper's learner, from zero for every new target;
* ``field``: target_mode field, learning alone;
* ``field_coached``: target_mode field in coached mode with the coach node's logic
  (:class:`~reach_rl_ros.node_logic.coach.CoachLoop`), which leads only targets the field
  does not know the way to from the start (``target_field.coach_below_familiarity``), for
  ``--coached-trials`` trials each, handing a trial over to the learner where it can lead no
  further (``--hand-over``, coaching.hand_over_below);
* ``field_remembered`` and ``remembered_coached``: the last two with the memory of postures
  leading a target's first trial where it knows a posture that touched it
  (``target_field.memory_leads``, the node's default; the other field ways are without it).

It prints, over the targets after the first (the ones met with something learned), how often
the first trial reached and its steps over the shortest path. The numbers in docs/RESULTS.md
("Over ROS: the learner node's target_mode field") come from

    .venv/bin/python scripts/any_target_loop.py --seeds 20 --out results/any_target_loop.json
    .venv/bin/python scripts/any_target_loop.py --seeds 20 --hand-over 0 \
        --out results/any_target_loop_no_hand_over.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.cli import demo_targets
from reach_rl_ros.config import Armar3Config, ExperimentConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
from reach_rl_ros.demo import FIELD_HAND_OVER
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.experiments.protocol import shortest_path_for
from reach_rl_ros.node_logic.coach import CoachLoop
from reach_rl_ros.node_logic.learner_loop import drive_in_process

WAYS = ("per_target", "field", "field_coached", "field_remembered", "remembered_coached")
COACHED_WAYS = ("field_coached", "remembered_coached")
REMEMBERING_WAYS = ("field_remembered", "remembered_coached")
"""The ways with the memory of postures leading (target_field.memory_leads, the node's
default); the field's other ways are without it."""


def node_config(way: str, seed: int, coached_trials: int, threshold: float,
                hand_over: float) -> LearnerNodeConfig:
    config = LearnerNodeConfig(seed=seed, autosave=False, load_on_start=False,
                               target_mode="per_target" if way == "per_target" else "field")
    config = dataclasses.replace(config, target_field=dataclasses.replace(
        config.target_field, memory_leads=way in REMEMBERING_WAYS))
    if way in COACHED_WAYS:
        config = dataclasses.replace(
            config, mode="coached",
            coaching=dataclasses.replace(config.coaching, trials=coached_trials,
                                         hand_over_below=hand_over),
            target_field=dataclasses.replace(config.target_field,
                                             coach_below_familiarity=threshold))
    return config


def run_seed(seed: int, targets: int, trials: int, coached_trials: int, threshold: float,
             hand_over: float) -> dict[str, Any]:
    """Every way on the seed's targets, each on an arm of its own (the arm's inverse
    kinematics starts from its last solution, so a shared one would make a way's trials
    depend on the ways before it)."""
    positions = [list(Armar3Config().target), *demo_targets(targets - 1, seed)]
    step = LearnerNodeConfig().action.step_length
    optimal = [shortest_path_for(ExperimentConfig(env="armar3").with_overrides(
        {"armar3.target": p})).steps(step) for p in positions]
    row: dict[str, Any] = {"seed": seed, "targets": positions, "optimal_steps": optimal}
    for way in WAYS:
        coach = CoachLoop(CoachNodeConfig()) if way in COACHED_WAYS else None
        _, results = drive_in_process(
            node_config(way, seed, coached_trials, threshold, hand_over),
            Armar3Arm(Armar3Config()),
            np.array(positions[0]), trials, coach=coach,
            next_targets=[np.array(p) for p in positions[1:]])
        row[way] = [{"steps": r.steps, "reached": r.reached, "phase": r.phase}
                    for r in results]
    return row


def summarise(rows: list[dict[str, Any]], trials: int) -> dict[str, Any]:
    """Over the targets after the first: first-trial success, its steps over the shortest
    (median, over those that reached), the share coached, and success over all trials."""
    out = {}
    for way in WAYS:
        first, ratio, coached, remembered, every = [], [], [], [], []
        for row in rows:
            for k in range(1, len(row["targets"])):
                trial = row[way][k * trials]
                first.append(trial["reached"])
                coached.append(trial["phase"] == "coached")
                remembered.append(trial["phase"] == "remembered")
                if trial["reached"]:
                    ratio.append(trial["steps"] / row["optimal_steps"][k])
                every += [t["reached"] for t in row[way][k * trials:(k + 1) * trials]]
        out[way] = {"first_trial_reached": float(np.mean(first)),
                    "first_over_optimal_median": float(np.median(ratio)) if ratio else None,
                    "first_within_1_5": sum(r <= 1.5 for r in ratio) / len(first),
                    "first_trials_coached": float(np.mean(coached)),
                    "first_trials_remembered": float(np.mean(remembered)),
                    "all_trials_reached": float(np.mean(every)), "targets": len(first)}
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--targets", type=int, default=8, help="targets per seed")
    parser.add_argument("--trials", type=int, default=3, help="trials per target")
    parser.add_argument("--coached-trials", dest="coached_trials", type=int, default=2)
    parser.add_argument("--threshold", type=float,
                        default=LearnerNodeConfig().target_field.coach_below_familiarity,
                        help="target_field.coach_below_familiarity")
    parser.add_argument("--hand-over", dest="hand_over", type=float, default=FIELD_HAND_OVER,
                        help="coaching.hand_over_below of field_coached (0: the report's, "
                             "the coach leads to the end)")
    parser.add_argument("--out", default="", help="JSON of every trial and the summary")
    args = parser.parse_args(argv)
    started = time.monotonic()
    rows = []
    for seed in range(args.seeds):
        rows.append(run_seed(seed, args.targets, args.trials, args.coached_trials,
                             args.threshold, args.hand_over))
        print(f"seed {seed} done, {time.monotonic() - started:.0f} s", flush=True)
    summary = summarise(rows, args.trials)
    for way, values in summary.items():
        print(way, json.dumps(values))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({"summary": summary, "args": vars(args),
                                              "rows": rows}, indent=1))


if __name__ == "__main__":
    main()

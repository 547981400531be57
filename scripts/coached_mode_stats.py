"""The learner node's coached mode, in-process: coached trials with the coach node's logic,
then learning alone, against the same seeds learning alone from the start.

It drives :class:`LearnerLoop` (the learner node's logic) against
the ARMAR-III environment with :class:`~reach_rl_ros.node_logic.coach.CoachLoop` (the coach node's
logic) answering every state, exactly as the nodes do over topics but without DDS, so many
seeds fit in a minute. The numbers in docs/RESULTS.md ("Coaching over topics") come from

    .venv/bin/python scripts/coached_mode_stats.py --seeds 20 --coached-trials 5
    .venv/bin/python scripts/coached_mode_stats.py --seeds 20 --coached-trials 20
    .venv/bin/python scripts/coached_mode_stats.py --seeds 20 --coached-trials 5 --source policy

With ``--source policy`` each seed's coach is a policy learned first: a learner of another
seed (1000 + seed) learns alone for ``--teacher-trials`` trials and saves its weights, which the
coach then reads, as the coach node would from a learner's weights file. ``--learner measured``
(or ``beyond_paper``) gives the learner and the coach's step that preset of
:mod:`reach_rl_ros.config.presets` instead of the nodes' own (``faithful``, the experiment
default), e.g. the learner the nodes had until 2026-12-18:

    .venv/bin/python scripts/coached_mode_stats.py --seeds 20 --coached-trials 5 --learner measured
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from reach_rl_ros.coaching.protocol import convergence_trial
from reach_rl_ros.config import Armar3Config, ExperimentConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
from reach_rl_ros.config.presets import (
    BEYOND_PAPER_LEARNER,
    FAITHFUL_LEARNER,
    MEASURED_LEARNER,
    LearnerPreset,
)
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.experiments.protocol import shortest_path_for
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.node_logic.coach import CoachLoop
from reach_rl_ros.node_logic.learner_loop import drive_in_process

LEARNERS: dict[str, LearnerPreset] = {"faithful": FAITHFUL_LEARNER,
                                       "measured": MEASURED_LEARNER,
                                       "beyond_paper": BEYOND_PAPER_LEARNER}
"""``--learner`` names: the nodes' own learner (the experiment default) and the two other
presets."""


def with_learner(config: LearnerNodeConfig, preset: LearnerPreset) -> LearnerNodeConfig:
    """The learner node's config with the preset's step, μ and γ."""
    return dataclasses.replace(
        config,
        action=dataclasses.replace(config.action, step_length=preset.step_length),
        learning=dataclasses.replace(config.learning, learning_rate=preset.learning_rate,
                                     discount=preset.discount))


def default_optimal_steps(step_length: float) -> float:
    """Shortest path of the default ARMAR-III task in steps of ``step_length`` units."""
    return float(shortest_path_for(ExperimentConfig(env="armar3")).steps(step_length))


def summary(runs: list[list[TrialResult]], optimal_steps: float) -> dict[str, float]:
    reached = np.array([[r.reached for r in run] for run in runs])
    steps = np.array([[r.steps for r in run] for run in runs], dtype=float)
    conv = np.array([convergence_trial(list(row)) for row in reached], dtype=float)
    good = reached & (steps <= 2 * optimal_steps)
    first_good = np.array([int(np.argmax(row)) + 1 if row.any() else row.size + 1
                           for row in good], dtype=float)
    return {"convergence_median": float(np.median(conv)), "convergence_mean": float(conv.mean()),
            "converged_within_2": float(np.mean(conv <= 2)),
            "first_within_2x_optimal_median": float(np.median(first_good)),
            "steps_first_3_median": float(np.median(steps[:, :3].sum(axis=1))),
            "success": float(reached.mean())}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--coached-trials", type=int, default=5)
    parser.add_argument("--free-trials", type=int, default=10)
    parser.add_argument("--variant", action="append",
                        help="euclidean | directional | no_recurrence (repeatable; default "
                             "directional)")
    parser.add_argument("--source", choices=("natural_posture", "policy"),
                        default="natural_posture", help="the coach's teacher")
    parser.add_argument("--teacher-trials", type=int, default=20,
                        help="trials the policy teacher learns alone first (--source policy)")
    parser.add_argument("--learner", choices=tuple(LEARNERS), default="faithful",
                        help="the learner's (and the coach's) step, μ and γ: the nodes' own "
                             "(faithful, the experiment default) or another preset")
    parser.add_argument("--out", type=Path, help="write the per-seed trials and summary here")
    args = parser.parse_args(argv)
    variants = args.variant or ["directional"]
    preset = LEARNERS[args.learner]
    optimal = default_optimal_steps(preset.step_length)
    env = Armar3Arm(Armar3Config())
    target = np.array(Armar3Config().target)
    base = with_learner(LearnerNodeConfig(autosave=False, load_on_start=False), preset)
    runs: dict[str, list[list[TrialResult]]] = {"none": [], **{v: [] for v in variants}}
    started = time.perf_counter()
    scratch = Path(tempfile.mkdtemp(prefix="coached_mode_"))
    teachers: list[dict[str, float]] = []
    for seed in range(args.seeds):
        cfg = dataclasses.replace(base, seed=seed)
        runs["none"].append(drive_in_process(cfg, env, target, args.free_trials)[1])
        coach_config = CoachNodeConfig(step_length=preset.step_length)
        if args.source == "policy":
            teacher, lessons = drive_in_process(dataclasses.replace(cfg, seed=1000 + seed), env,
                                                target, args.teacher_trials)
            weights = scratch / f"teacher_{seed}.npz"
            teacher.agent.save(weights)
            coach_config = CoachNodeConfig(source="policy", weights_dir=str(scratch),
                                           weights_file=weights.name,
                                           step_length=preset.step_length)
            last = lessons[-5:]
            teachers.append({"reached_last_5": float(np.mean([r.reached for r in last])),
                             "steps_last_5": float(np.mean([r.steps for r in last]))})
        for variant in variants:
            rule = dataclasses.replace(cfg.coaching.coach_rule, variant=variant)
            coaching = dataclasses.replace(cfg.coaching, trials=args.coached_trials,
                                           coach_rule=rule)
            coach = CoachLoop(coach_config)
            _, results = drive_in_process(dataclasses.replace(cfg, mode="coached",
                                                              coaching=coaching),
                                          env, target, args.coached_trials + args.free_trials,
                                          coach=coach)
            assert all(r.phase == "coached" for r in results[:args.coached_trials])
            runs[variant].append(results[args.coached_trials:])
    out = {"seeds": args.seeds, "source": args.source, "learner": preset.overrides,
           "teachers": teachers,
           "coached_trials": args.coached_trials,
           "free_trials": args.free_trials, "seconds": time.perf_counter() - started,
           "optimal_steps": optimal,
           "summary": {k: summary(v, optimal) for k, v in runs.items()},
           "runs": {k: [[(r.steps, r.reached) for r in run] for run in v]
                    for k, v in runs.items()}}
    for name, row in out["summary"].items():
        print(f"{name:14s} " + "  ".join(f"{k} {v:.3g}" for k, v in row.items()))
    if teachers:
        print("teachers: last 5 trials reached "
              f"{np.mean([t['reached_last_5'] for t in teachers]):.2f}, "
              f"{np.mean([t['steps_last_5'] for t in teachers]):.1f} steps")
    print(f"{out['seconds']:.0f} s")
    if args.out:
        args.out.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

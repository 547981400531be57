"""Where the coaching teacher's paths go in the arena (why its field in Fig. 3 loops).

Trains the teachers of ``reach-rl coach-experiment`` (the arena's setup, the same seeds as
its repeats: ``(seed, repeat, 1)``) and records every posture of their last 10 trials, to
measure how far the paths they learned stray from the straight line to the goal. The numbers
in docs/RESULTS.md (near the teacher's field) come from

    .venv/bin/python scripts/coach_teacher_paths.py --repeats 50
    .venv/bin/python scripts/coach_teacher_paths.py --repeats 50 --set reward.punishment_max=0
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np

from reach_rl_ros.coaching.protocol import arena_defaults
from reach_rl_ros.config import ExperimentConfig, parse_value
from reach_rl_ros.config.coaching import CoachingConfig
from reach_rl_ros.envs import Arena2D
from reach_rl_ros.learners.agent import ReachingAgent, run_trials

LAST = 10
"""The teacher's last trials measured (those the coaching tables report)."""
OFF_LINE_DEG = 45.0
"""A step counts as off the line when its direction is this far from the goal's."""


def teacher_paths(config: ExperimentConfig, repeat: int, trials: int
                  ) -> list[tuple[np.ndarray, bool]]:
    """The postures (start included) and success of the teacher's last :data:`LAST` trials."""
    env = Arena2D(config.arena)
    teacher = ReachingAgent((config.protocol.seed, repeat, 1), env.dims, config.kernels,
                            config.action, config.learning, config.reward, config.path_limit,
                            env.low, env.high)
    paths = []
    states: list[np.ndarray] = []
    for _ in range(trials):
        states[:] = [np.asarray(env.start, dtype=float)]
        [result] = run_trials(teacher, env, 1,
                              watcher=lambda _d, state, _x, _t: states.append(state.copy()))
        paths.append((np.array(states), result.reached))
    return paths[-LAST:]


def path_measures(path: np.ndarray, goal: np.ndarray, zone: float) -> dict[str, float]:
    """Top of the path, share of steps more than :data:`OFF_LINE_DEG` off the goal's
    direction, share that approached the goal centre (those reward D pays), share in the
    constraint punishment's zone."""
    steps = np.diff(path, axis=0)
    to_goal = goal - path[:-1]
    cos = (steps * to_goal).sum(axis=1) / np.maximum(
        np.linalg.norm(steps, axis=1) * np.linalg.norm(to_goal, axis=1), 1e-12)
    near_border = np.minimum(path[1:], 10000.0 - path[1:]).min(axis=1) < zone
    return {"max_y": float(path[:, 1].max()),
            "off_line": float(np.mean(cos < np.cos(np.radians(OFF_LINE_DEG)))),
            "approached": float(np.mean(np.linalg.norm(goal - path[1:], axis=1)
                                        < np.linalg.norm(to_goal, axis=1))),
            "in_zone": float(near_border.mean())}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    overrides = {"protocol.seed": args.seed}
    for item in args.set:
        key, value = item.split("=", 1)
        overrides[key.strip()] = parse_value(value.strip())
    config = arena_defaults().with_overrides(overrides)
    goal = np.asarray(config.arena.goal_centre, dtype=float)
    zone = config.reward.punishment_zone * 10000.0
    rows = [path_measures(path, goal, zone) | {"steps": len(path) - 1}
            for repeat in range(args.repeats)
            for path, reached in teacher_paths(config, repeat, CoachingConfig().teacher_trials)
            if reached]
    out = {"set": args.set, "repeats": args.repeats, "reached_paths": len(rows),
           "paths_above_y_8500": float(np.mean([r["max_y"] > 8500 for r in rows])),
           **{f"{k}_median": float(np.median([r[k] for r in rows]))
              for k in ("max_y", "steps", "off_line", "approached", "in_zone")},
           **{f"{k}_mean": float(np.mean([r[k] for r in rows]))
              for k in ("max_y", "steps", "off_line", "approached", "in_zone")}}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Why some paper-arm goals are hard: reward D on the shortest path, greedy descent, test paths.

Four measurements per goal, at the learner's step length (default 150 units):

1. The straight angle-space line from the start to the nearest touching posture
   (:func:`~reach_rl_ros.experiments.optimal.nearest_touching_posture`), cut into steps: the
   hand's distance along it, the steps on which it rises, the steps reward D pays nothing
   (the distance rises, or the hand is at least ``reward.distance_offset`` from the target,
   where the ramp max(0, offset − x) is zero), and the steps on which D pays less than 0.9 ×
   the best step of the 4-D direction sphere from the same posture would.
2. The greedy hand-distance descent from the start: at each step the direction (of a fixed
   sample of the sphere, inside the box) that brings the hand nearest; no learning, no noise.
   Its steps against the shortest path say whether D's greedy optimum is the shortest path.
3. Trained learners (numpy engine, traced one at a time; the same runs as a sweep's repeats
   0, 1, … of the seed): their first test trials' paths, the share of steps on the reward's
   zero plateau, in the constraint punishment zone, approaching, and the retries per step.
   The protocol's trials run in order, so the first N test trials here are the sweep's.
4. The same learners' weights after those trials, at (a sample of) the postures they visited,
   per hand-distance band: the cosine of the learned direction (Δ of eq. 2) with the greedy
   step, and the share of postures where a Q value is negative (only the constraint
   punishment makes one: D's rewards are ≥ 0); and the share of the kernels active at the
   start and at the nearest touching posture whose sphere reaches into the punishment zone.

The learner is the best setting of docs/RESULTS.md (μ 1, γ 0, D + punishment 100, step 150,
c 1.0, with the undo); ``--set`` changes it as for reach-rl.

    .venv/bin/python scripts/far_goal_diagnosis.py
    .venv/bin/python scripts/far_goal_diagnosis.py --set reward.distance_offset=4
    .venv/bin/python scripts/far_goal_diagnosis.py "--goals=-1.2,-0.6,0.6|0.3,1.2,0.9"

About 90 s for the six goals with the defaults.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from reach_rl_ros.config import ExperimentConfig, parse_value
from reach_rl_ros.core.rewards import constraint_punishment, distance_reward, step_reward
from reach_rl_ros.experiments.protocol import make_env, shortest_path_for
from reach_rl_ros.learners.batch import LearnerBatch

GOALS = ("0.3,1.2,0.9", "-0.6,-1.0,-1.2", "1.2,-0.8,0.6", "-1.0,0.8,0.8", "-1.2,-0.6,0.6",
         "0.0,-1.4,0.4")
"""The default goal and the five others, in the order of RESULTS.md's per-goal table."""
BEST = {"reward.structure": "D", "reward.punishment_max": 100.0,
        "learning.learning_rate": 1.0, "learning.discount": 0.0,
        "action.step_length": 150.0, "action.smoothing": 1.0}
"""RESULTS.md's best setting (the undo is the default)."""


def d_reward(previous: np.ndarray, current: np.ndarray, config: ExperimentConfig) -> np.ndarray:
    """Reward D of a step from distance ``previous`` to ``current`` (no touch bonus)."""
    reward = dataclasses.replace(config.reward, structure="D", touch_bonus=False)
    return step_reward(previous, current, np.zeros(np.shape(current), bool), previous, reward)


def sphere(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(count, 4))
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def in_zone(states: np.ndarray, env, config: ExperimentConfig) -> np.ndarray:
    """Whether any angle is inside the constraint punishment zone (whatever its maximum)."""
    unit = dataclasses.replace(config.reward, punishment_max=1.0)
    return np.any(constraint_punishment(states, env.low, env.high, unit) > 0.0, axis=1)


def best_steps(env, states: np.ndarray, dirs: np.ndarray, step: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per state, the reachable posture of the direction sample that brings the hand nearest,
    and that distance."""
    out = np.empty_like(states)
    dist = np.empty(len(states))
    for i, s in enumerate(states):
        cand = s + step * dirs
        cand = cand[np.all((cand >= env.low) & (cand <= env.high), axis=1)]
        d = env.distance(cand)
        j = int(np.argmin(d))
        out[i], dist[i] = cand[j], d[j]
    return out, dist


def line_profile(config: ExperimentConfig, dirs: np.ndarray) -> dict[str, float]:
    """Measurement 1: the straight line to the nearest touching posture, step by step."""
    env = make_env(config)
    shortest = shortest_path_for(config)
    step = config.action.step_length
    n = int(np.ceil(shortest.distance / step))
    t = np.minimum(1.0, np.arange(n + 1) * step / shortest.distance)
    points = env.start + t[:, None] * (shortest.posture - env.start)
    d = env.distance(points)
    pays = d_reward(d[:-1], d[1:], config)
    _, greedy_d = best_steps(env, points[:-1], dirs, step)
    greedy_pays = d_reward(d[:-1], greedy_d, config)
    return {
        "shortest": shortest.distance / step, "start_distance": float(d[0]),
        "max_rise": float(np.max(np.diff(d))), "rising": int(np.sum(np.diff(d) > 0)),
        "steps": n, "zero_pay": int(np.sum(pays == 0.0)),
        "below_greedy": int(np.sum(pays < 0.9 * greedy_pays)),
        "start_reward": float(distance_reward(np.array([d[0] - 0.01]), config.reward)[0]),
        "zone": int(np.sum(in_zone(points, env, config))),
        "bands": band_counts(d[:-1]),
        "border": float(np.min(np.minimum(shortest.posture - env.low,
                                          env.high - shortest.posture))),
    }


def greedy_descent(config: ExperimentConfig, dirs: np.ndarray, limit: int = 500
                   ) -> dict[str, float]:
    """Measurement 2: the best step of the direction sample at each step, from the start."""
    env = make_env(config)
    shortest = shortest_path_for(config)
    step = config.action.step_length
    state = np.asarray(env.start, dtype=float)[None]
    dist = float(env.distance(state)[0])
    path = [state[0]]
    while dist > env.radius and len(path) <= limit:
        new, new_d = best_steps(env, state, dirs, step)
        if new_d[0] >= dist:
            break
        state, dist = new, float(new_d[0])
        path.append(state[0])
    points = np.array(path)
    d = env.distance(points)
    offset = config.reward.distance_offset
    return {
        "steps": len(path) - 1, "reached": dist <= env.radius,
        "ratio": (len(path) - 1) / (shortest.distance / step),
        "plateau": int(np.sum(d[1:] >= offset)),
        "zone": int(np.sum(in_zone(points[1:], env, config))),
        "end_from_start": float(np.linalg.norm(points[-1] - env.start)) / step,
        "end_from_nearest": float(np.linalg.norm(points[-1] - shortest.posture)) / step,
        "end": points[-1], "bands": band_counts(d[:-1]),
    }


BANDS = (3.0, 2.5, 1.5, 0.8)
"""Hand-distance bands: ≥ 3 (D pays 0 at its default offset), 2.5–3 (an approaching step
pays < 0.125), 1.5–2.5, 0.8–1.5, < 0.8 (the target's radius is 0.42)."""


def band_counts(d: np.ndarray) -> np.ndarray:
    """Steps taken from a hand distance in each band (≥ BANDS[0], …, < BANDS[-1])."""
    edges = np.array(BANDS)
    return np.bincount(np.sum(d[:, None] < edges, axis=1), minlength=len(BANDS) + 1)


def reaches_zone(layout, env, config: ExperimentConfig, posture: np.ndarray) -> float:
    """The share of the kernels active at ``posture`` whose sphere reaches into the
    constraint punishment zone (so a punished step anywhere in it is learned there)."""
    zone = config.reward.punishment_zone * (env.high - env.low)
    active = np.sum((layout.centers - posture) ** 2, axis=1) < layout.radii**2
    c, r = layout.centers[active], layout.radii[active, None]
    near = np.any((c - r < env.low + zone) | (c + r > env.high - zone), axis=1)
    return float(near.mean()) if near.size else float("nan")


def policy_by_band(batch: LearnerBatch, env, postures: np.ndarray, dirs: np.ndarray,
                   step: float) -> np.ndarray:
    """At ``postures``, with the learner's current weights: per distance band, the postures,
    the summed cosine of the learned direction (Δ of eq. 2) with the greedy best step, and
    how many have a negative Q (a unit whose mean weight a punishment made negative; D's
    rewards are ≥ 0). Rows: bands; columns: count, cosine sum, negative-Q count."""
    active = batch.index.active(np.zeros(len(postures), dtype=np.int64), postures)
    q = batch.q.q_values_flat(active)
    delta = q[:, 0::2] - q[:, 1::2]
    norm = np.linalg.norm(delta, axis=1)
    best, _ = best_steps(env, postures, dirs, step)
    greedy = (best - postures) / step
    cos = np.where(norm > 0, np.einsum("nd,nd->n", delta, greedy) / np.maximum(norm, 1e-300),
                   0.0)
    band = np.sum(env.distance(postures)[:, None] < np.array(BANDS), axis=1)
    out = np.zeros((len(BANDS) + 1, 3))
    np.add.at(out, (band, 0), 1.0)
    np.add.at(out, (band, 1), cos)
    np.add.at(out, (band, 2), (q < 0).any(axis=1))
    return out


def traced(config: ExperimentConfig, repeats: int, test_trials: int,
           greedy_end: np.ndarray, dirs: np.ndarray, sample: int = 1500) -> dict[str, float]:
    """Measurement 3: trained learners' first test trials, traced; measurement 4: their
    weights after those trials at (up to ``sample`` of) the postures they visited."""
    env = make_env(config)
    shortest = shortest_path_for(config)
    p = config.protocol
    offset = config.reward.distance_offset
    trials = p.train_trials + test_trials
    learn = np.concatenate([np.ones(p.train_trials, dtype=bool),
                            np.full(test_trials, p.learn_during_test)])
    steps = reached = plateau = zone = approach = retries = 0
    success_steps: list[int] = []
    bands: list[np.ndarray] = []
    ends: list[np.ndarray] = []
    policy = np.zeros((len(BANDS) + 1, 3))
    kernels_near, kernels_start = [], []
    for i in range(repeats):
        batch = LearnerBatch(env, [(p.seed, i)], config.kernels, config.action, config.learning,
                             config.reward, config.path_limit)
        rec = batch.run(trials, learn=learn, trace_learner=0, engine="numpy")
        for t in range(p.train_trials, trials):
            path = rec.paths[t]
            d = env.distance(path)
            steps += len(path) - 1
            plateau += int(np.sum(d[:-1] >= offset))
            zone += int(np.sum(in_zone(path[1:], env, config)))
            approach += int(np.sum(np.diff(d) < 0))
            retries += int(rec.retries[0, t])
            if rec.reached[0, t]:
                reached += 1
                success_steps.append(len(path) - 1)
                bands.append(band_counts(d[:-1]))
                ends.append(path[-1])
        visited = np.vstack([rec.paths[t][:-1] for t in range(p.train_trials, trials)])
        visited = visited[::max(1, len(visited) // sample)]
        policy += policy_by_band(batch, env, visited, dirs, config.action.step_length)
        kernels_near.append(reaches_zone(batch.layouts[0], env, config, shortest.posture))
        kernels_start.append(reaches_zone(batch.layouts[0], env, config, env.start))
    n = repeats * test_trials
    step = config.action.step_length
    end = np.array(ends) if ends else np.full((1, env.dims), np.nan)
    return {
        "success": reached / n,
        "ratio": float(np.mean(success_steps)) / (shortest.distance / step)
        if success_steps else float("nan"),
        "plateau": plateau / steps, "zone": zone / steps, "approach": approach / steps,
        "retries": retries, "steps": steps,
        "bands": np.mean(bands, axis=0) if bands else np.full(len(BANDS) + 1, np.nan),
        "end_from_start": float(np.mean(np.linalg.norm(end - env.start, axis=1))) / step,
        "end_from_nearest": float(np.mean(np.linalg.norm(end - shortest.posture, axis=1)))
        / step,
        "end_from_greedy": float(np.mean(np.linalg.norm(end - greedy_end, axis=1))) / step,
        "end_border": float(np.mean(np.min(np.minimum(end - env.low, env.high - end),
                                           axis=1))),
        "policy": policy, "kernels_near": float(np.mean(kernels_near)),
        "kernels_start": float(np.mean(kernels_start)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--goals", default="|".join(GOALS), metavar="X,Y,Z|X,Y,Z",
                        help="paper-arm targets separated by | (default: the six of "
                        "RESULTS.md); write --goals=… when the first starts with a minus")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="change the learner (on top of the best setting)")
    parser.add_argument("--directions", type=int, default=4000,
                        help="directions of the 4-D sphere sample (default 4000)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="learners traced per goal: repeats 0.. of the seed (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="protocol seed (default 0)")
    parser.add_argument("--test-trials", type=int, default=20,
                        help="first test trials traced per learner (default 20)")
    parser.add_argument("--no-trace", action="store_true", help="skip measurements 3 and 4")
    args = parser.parse_args()
    args.goals = [g.strip() for g in args.goals.split("|")]
    overrides = dict(BEST, **{"protocol.seed": args.seed})
    for item in args.set:
        key, value = item.split("=", 1)
        overrides[key.strip()] = parse_value(value.strip())
    dirs = sphere(args.directions, 0)
    started = time.perf_counter()
    configs = [ExperimentConfig().with_overrides(
        dict(overrides, **{"paper_arm.target": [float(v) for v in g.split(",")]}))
        for g in args.goals]
    offset = configs[0].reward.distance_offset
    step = configs[0].action.step_length

    bands = "steps from distance ≥ 3 / 2.5–3 / 1.5–2.5 / 0.8–1.5 / < 0.8"
    lines = [line_profile(c, dirs) for c in configs]
    greedy = [greedy_descent(c, dirs) for c in configs]
    print(f"1. The straight line in angle space, steps of {step:g} units; D pays 0 where the "
          f"distance rises or is ≥ {offset:g}")
    print("| goal | shortest (steps) | start distance | D's approach reward at the start | "
          "steps rising (max rise) | steps D pays 0 | steps D pays < 0.9 × greedy | "
          f"steps in punishment zone | nearest touching posture from a border (units) | "
          f"{bands} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for g, v in zip(args.goals, lines):
        print(f"| ({g}) | {v['shortest']:.1f} | {v['start_distance']:.2f} | "
              f"{v['start_reward']:.3f} | {v['rising']} ({v['max_rise']:+.3f}) | "
              f"{v['zero_pay']}/{v['steps']} | {v['below_greedy']}/{v['steps']} | "
              f"{v['zone']} | {v['border']:.0f} | "
              f"{' / '.join(str(int(b)) for b in v['bands'])} |")

    print(f"\n2. Greedy hand-distance descent from the start ({args.directions} directions, "
          "inside the box, no noise)")
    print("| goal | greedy steps | reached | greedy / shortest | steps at distance ≥ offset | "
          "steps in punishment zone | end posture from start / from the nearest touching "
          f"posture (steps) | {bands} |")
    print("|---|---|---|---|---|---|---|---|")
    for g, v in zip(args.goals, greedy):
        print(f"| ({g}) | {v['steps']} | {'yes' if v['reached'] else 'no'} | "
              f"{v['ratio']:.2f} | {v['plateau']} | {v['zone']} | "
              f"{v['end_from_start']:.1f} / {v['end_from_nearest']:.1f} | "
              f"{' / '.join(str(int(b)) for b in v['bands'])} |")

    if not args.no_trace:
        print(f"\n3. Traced learners: repeats 0–{args.repeats - 1} of seed {args.seed}, test "
              f"trials 1–{args.test_trials}; shares of all their steps, then per successful "
              "trial")
        print("| goal | success % | mean / shortest | at distance ≥ offset | in punishment "
              "zone | approaching | retries / steps | "
              f"{bands}, per successful trial | end posture from start / from the nearest "
              "touching posture / from the greedy end (steps) | end posture from a border "
              "(units) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        found = []
        for g, c, gr in zip(args.goals, configs, greedy):
            v = traced(c, args.repeats, args.test_trials, gr["end"], dirs)
            found.append(v)
            print(f"| ({g}) | {100 * v['success']:.0f} | {v['ratio']:.2f} | "
                  f"{100 * v['plateau']:.0f} % | {100 * v['zone']:.1f} % | "
                  f"{100 * v['approach']:.0f} % | {v['retries']} / {v['steps']} | "
                  f"{' / '.join(f'{b:.1f}' for b in v['bands'])} | "
                  f"{v['end_from_start']:.1f} / {v['end_from_nearest']:.1f} / "
                  f"{v['end_from_greedy']:.1f} | {v['end_border']:.0f} |")
        print("\n4. The same learners' weights after those trials, at the postures they visited "
              "(per distance band: postures, mean cosine of Δ with the greedy step, % with a "
              "negative Q), and the share of kernels active at the start / at the nearest "
              "touching posture that reach into the punishment zone")
        print("| goal | ≥ 3 | 2.5–3 | 1.5–2.5 | 0.8–1.5 | < 0.8 | kernels into the zone, "
              "start / nearest |")
        print("|---|---|---|---|---|---|---|")
        for g, v in zip(args.goals, found):
            cells = [f"{n:.0f}: {s / n:.2f}, {100 * neg / n:.0f} %" if n else "–"
                     for n, s, neg in v["policy"]]
            print(f"| ({g}) | {' | '.join(cells)} | {100 * v['kernels_start']:.0f} % / "
                  f"{100 * v['kernels_near']:.0f} % |")
    print(f"\n{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()

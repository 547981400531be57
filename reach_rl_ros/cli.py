"""The ``reach-rl`` command: experiments, sweeps of the paper's figures, and plots.

    reach-rl experiment --reward D --punishment 35 --repeats 50 --jobs 2 --out results.json
    reach-rl sweep --figure fig6cd --repeats 50 --jobs 2 --out-dir results/
    reach-rl sweep --figure fig6cd --repeats 50 --backend ray --address auto
    reach-rl plot results.json --out results.png
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import (
    BACKENDS,
    ENVIRONMENTS,
    REWARD_STRUCTURES,
    UNITS_PER_TURN,
    Armar3Config,
    BackendConfig,
    ConfigError,
    ExperimentConfig,
    GeneralizeConfig,
    parse_value,
)
from reach_rl_ros.experiments.figures import FIGURES, figure_conditions
from reach_rl_ros.experiments.protocol import (
    add_oracle,
    default_jobs,
    make_env,
    run_condition,
    shortest_path_for,
    swapped,
)


def _floats(text: str, count: int, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise ConfigError(f"{name} must be {count} comma-separated numbers, got {text!r}") from exc
    if len(values) != count:
        raise ConfigError(f"{name} must be {count} comma-separated numbers, got {text!r}")
    return values


def load_config_file(path: str) -> dict[str, Any]:
    """A YAML (or JSON) file of sections, as written in config/experiment.yaml."""
    text = Path(path).read_text()
    if path.endswith(".json"):
        data = json.loads(text)
    else:
        import yaml

        data = yaml.safe_load(text) or {}
    if "reach_rl_ros" in data:  # also accept the ROS-style top level of our YAML files
        data = data["reach_rl_ros"]
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of config sections")
    return data


def config_from_args(args: argparse.Namespace) -> ExperimentConfig:
    base = ExperimentConfig()
    if getattr(args, "config", None):
        base = ExperimentConfig.from_dict(load_config_file(args.config))
    overrides: dict[str, Any] = {}
    if args.env is not None:
        overrides["env"] = args.env
    if args.reward is not None:
        overrides["reward.structure"] = args.reward
    if args.punishment is not None:
        overrides["reward.punishment_max"] = args.punishment
    for name in ("train_trials", "test_trials", "repeats", "seed"):
        value = getattr(args, name)
        if value is not None:
            overrides[f"protocol.{name}"] = value
    for item in args.set or []:
        if "=" not in item:
            raise ConfigError(f"--set takes key=value, got {item!r}")
        key, value = item.split("=", 1)
        overrides[key.strip()] = parse_value(value.strip())
    task = "armar3" if overrides.get("env", base.env) == "armar3" else "paper_arm"
    if args.goal is not None:
        overrides[f"{task}.target"] = _floats(args.goal, 3, "--goal")
    if args.start is not None:
        overrides[f"{task}.start_deg"] = _floats(args.start, 4, "--start")
    config = base.with_overrides(overrides)
    if getattr(args, "swap", False):
        config = swapped(config)
    return config


def _add_condition_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML/JSON file of config sections (see config/)")
    p.add_argument("--env", choices=list(ENVIRONMENTS), default=None,
                   help="paper-arm: the paper's abstract arm; armar3: the ARMAR-III arm (IK)")
    p.add_argument("--reward", default=None,
                   help="reward structure: A, B, C (= C2), C1, C2, D, D_const, D_away, E")
    p.add_argument("--punishment", type=float, default=None,
                   help="maximal constraint punishment (0 = none)")
    p.add_argument("--train-trials", dest="train_trials", type=int, default=None)
    p.add_argument("--test-trials", dest="test_trials", type=int, default=None)
    p.add_argument("--repeats", type=int, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--goal", default=None, help="target centre x,y,z (armar3: metres in "
                   "base_link, REP 103: x forward, y left, z up)")
    p.add_argument("--start", default=None, help="start posture in degrees: a1,p1,a2,p2 "
                   "(armar3: upper-arm elevation, yaw, forearm elevation, yaw)")
    p.add_argument("--swap", action="store_true",
                   help="exchange start and goal (start at the touching posture nearest to the "
                        "start, target where the start puts the hand)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="any config field, e.g. learning.discount=0.8 (repeatable)")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: this machine's cores, at most 8); with "
                        "--backend ray, tasks per condition (default: the cluster's CPUs)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_backend_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=list(BACKENDS), default="pool",
                   help="where the repeats run: pool (processes on this machine, default) or "
                        "ray (Ray tasks; pip install ray); the runs are the same")
    p.add_argument("--address", default="",
                   help="ray: the cluster to join (auto, or the head's host:port that `ray "
                        "start --head` prints); default: a local Ray instance")


def backend_from_args(args: argparse.Namespace) -> BackendConfig:
    """--backend, --jobs and --address as a BackendConfig. Without --jobs the pool uses this
    machine's cores and Ray one task per CPU of its cluster."""
    kind = getattr(args, "backend", "pool")
    jobs = args.jobs if args.jobs is not None else (0 if kind == "ray" else default_jobs())
    return BackendConfig(kind=kind, jobs=jobs, address=getattr(args, "address", ""))


def _progress(total: int, label: str, quiet: bool) -> Any:
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="repeat", file=sys.stderr)


def _print_summary(label: str, summary: dict[str, Any]) -> None:
    def fmt(v: float, spec: str = ".1f") -> str:
        return _cell(v, spec, missing="n/a")

    print(f"{label}: test steps {fmt(summary['test_mean_steps'])} ± "
          f"{fmt(summary['test_steps_sd'])} (optimal {fmt(summary['optimal_steps'])}, "
          f"×{fmt(summary['steps_over_optimal'], '.2f')}), "
          f"test success {fmt(100 * summary['test_success_rate'])} %, "
          f"first success (median trial) {fmt(summary['first_success_trial_median'], '.0f')}, "
          f"diverged {summary['diverged_repeats']}/{summary['repeats']}")


def cmd_experiment(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    backend = backend_from_args(args)
    bar = _progress(config.protocol.repeats, "repeats", args.quiet)
    result = run_condition(config, progress=bar.update if bar else None,
                           trace_first=args.trace, backend=backend)
    if bar:
        bar.close()
    if args.oracle:
        add_oracle(result, config)
    _print_summary(f"{config.reward.structure} p={config.reward.punishment_max:g}",
                   result["summary"])
    t = result["timing"]
    print(f"{t['steps']} steps in {t['wall_seconds']:.1f} s wall "
          f"({t['steps'] / max(t['compute_seconds'], 1e-9):.0f} steps/s per process, "
          f"engine {'+'.join(t['engines'])})")
    if args.out:
        write_json(args.out, result)
        print(f"wrote {args.out}")
    return 0


def write_json(path: str, data: Any) -> None:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, allow_nan=True))


def grid_conditions(base: ExperimentConfig, grid: list[str]
                    ) -> list[tuple[str, ExperimentConfig]]:
    """The cartesian product of ``--grid key=v1,v2,...`` options, applied to ``base``."""
    axes: list[tuple[str, list[Any]]] = []
    for item in grid:
        if "=" not in item:
            raise ConfigError(f"--grid takes key=v1,v2,..., got {item!r}")
        key, values = item.split("=", 1)
        parsed = [parse_value(v.strip()) for v in values.split("|" if "|" in values else ",")]
        axes.append((key.strip(), parsed))
    out = []
    for combo in itertools.product(*[values for _, values in axes]):
        overrides = {key: value for (key, _), value in zip(axes, combo)}
        label = "_".join(f"{key.split('.')[-1]}={value}" for key, value in overrides.items())
        out.append((label.replace("/", "-").replace(" ", ""), base.with_overrides(overrides)))
    return out


def vary_conditions(base: ExperimentConfig, vary: list[str]
                    ) -> list[tuple[str, ExperimentConfig]]:
    """The base condition, then each ``--vary key=v1,v2`` value changed alone."""
    out = [("default", base)]
    for item in vary:
        for label, config in grid_conditions(base, [item]):
            if config != base:
                out.append((label, config))
    return out


def cmd_sweep(args: argparse.Namespace) -> int:
    base = config_from_args(args)
    backend = backend_from_args(args)
    if args.grid or args.vary:
        names = [args.name or "grid"]
    elif args.figure:
        names = list(FIGURES) if args.figure == "all" else [args.figure]
    else:
        raise ConfigError("sweep needs --figure, --grid or --vary")
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        if args.vary:
            conditions = vary_conditions(base, args.vary)
            caption = "one at a time: " + "; ".join(args.vary)
        elif args.grid:
            conditions = grid_conditions(base, args.grid)
            caption = "grid: " + "; ".join(args.grid)
        else:
            conditions = figure_conditions(name, base)
            caption = FIGURES[name]["caption"]
        entries = []
        for label, config in conditions:
            file = out_dir / name / f"{label}.json"
            previous = json.loads(file.read_text()) if args.resume and file.exists() else None
            # Compare as JSON: tuples in the config come back from a file as lists.
            wanted = json.loads(json.dumps(config.to_dict()))
            if previous is not None and previous.get("config") == wanted:
                result = previous  # same condition already run: resume a long sweep
            else:
                bar = _progress(config.protocol.repeats, f"{name} {label}", args.quiet)
                result = run_condition(config, progress=bar.update if bar else None,
                                       backend=backend)
                if bar:
                    bar.close()
                write_json(str(file), result)
            _print_summary(f"{name} {label}", result["summary"])
            entries.append({"label": label, "file": f"{name}/{file.name}",
                            "summary": result["summary"],
                            "timing": result["timing"]})
        write_json(str(out_dir / f"{name}.json"),
                   {"schema": "reach_rl_ros.sweep/1", "figure": name, "caption": caption,
                    "command": " ".join(["reach-rl", *sys.argv[1:]]), "conditions": entries})
        print(f"wrote {out_dir / (name + '.json')}")
    return 0


def cmd_task(args: argparse.Namespace) -> int:
    """The physical limit of the configured task: shortest path and the noisy oracle."""
    from reach_rl_ros.experiments.optimal import straight_line_oracle

    config = config_from_args(args)
    env = make_env(config)
    shortest = shortest_path_for(config)
    oracle = straight_line_oracle(env, shortest.posture, config.action)
    task = config.armar3 if config.env == "armar3" else config.paper_arm
    if config.env == "armar3":
        deg = [round(float(v), 1) for v in config.armar3.to_degrees(shortest.posture)]
    else:
        deg = [round(float(v) * 360.0 / UNITS_PER_TURN, 1) for v in shortest.posture]
    print(f"start {list(task.start_deg)} deg, hand "
          f"{[round(float(v), 3) for v in env.hand(env.start[None])[0]]}, target "
          f"{list(task.target)}, start distance {env.distance(env.start[None])[0]:.3f}")
    print(f"nearest touching posture {deg} deg, {shortest.distance:.0f} units away: "
          f"optimal_steps {shortest.steps(config.action.step_length):.2f}")
    print(f"noisy straight-line oracle: {oracle['mean_steps']:.2f} ± {oracle['sd_steps']:.2f} "
          f"steps, success {100 * oracle['success_rate']:.1f} %")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from reach_rl_ros.experiments.plots import plot_file

    for path in args.files:
        out = args.out if args.out and len(args.files) == 1 else str(Path(path).with_suffix(".png"))
        gallery = [int(v) for v in args.repeats.split(",")] if args.repeats else None
        trials = None
        if args.hand_paths not in (None, "auto"):
            trials = [int(v) - 1 for v in args.hand_paths.split(",")]
        plot_file(path, out, repeat=args.repeat, gallery=gallery, paths=trials,
                  draw_paths=args.hand_paths is not None)
        print(f"wrote {out}")
    return 0


def _cell(value: Any, spec: str, missing: str = "–") -> str:
    """A number formatted with ``spec``, or ``missing`` for None and NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return missing
    return format(value, spec)


def markdown_table(index: dict[str, Any]) -> str:
    """A sweep index as the Markdown table the docs quote."""
    lines = ["| condition | test steps mean ± sd | median | × optimal | test success % | "
             "per-repeat success % (min) | first good trial (median) | diverged |",
             "|---|---|---|---|---|---|---|---|"]
    for c in index["conditions"]:
        s = c["summary"]
        per = s["test_success_rate_per_repeat"]
        lines.append(
            f"| {c['label']} | {_cell(s['test_mean_steps'], '.1f')} ± "
            f"{_cell(s['test_steps_sd'], '.1f')} | {_cell(s['test_median_steps'], '.0f')} | "
            f"{_cell(s['steps_over_optimal'], '.2f')} | "
            f"{_cell(100 * s['test_success_rate'], '.1f')} | "
            f"{_cell(100 * per['mean'], '.1f')} ({_cell(100 * per.get('min', math.nan), '.0f')})"
            f" | {_cell(s.get('first_good_trial_median', math.nan), '.0f')} | "
            f"{s['diverged_repeats']}/{s['repeats']} |")
    return "\n".join(lines) + "\n"


def cmd_table(args: argparse.Namespace) -> int:
    for path in args.files:
        index = json.loads(Path(path).read_text())
        if not str(index.get("schema", "")).startswith("reach_rl_ros.sweep"):
            raise ValueError(f"{path}: not a sweep index file")
        print(f"`{index.get('command', '')}`\n")
        sys.stdout.write(markdown_table(index))
    return 0


def cmd_archetypes(args: argparse.Namespace) -> int:
    """Fig. 4's archetypes counted over the repeats of result files (experiments.archetypes)."""
    from reach_rl_ros.experiments.archetypes import archetype_table, count_files, plot_archetypes

    labels = args.label or []
    if len(labels) > len(args.files):
        raise ValueError(f"{len(labels)} labels for {len(args.files)} files")
    files = {(labels[i] if i < len(labels) else f"{Path(path).parent.name}/{Path(path).stem}"):
             path for i, path in enumerate(args.files)}
    counts = count_files(files, args.good_factor)
    sys.stdout.write(archetype_table(counts))
    if args.plot:
        plot_archetypes(counts, args.plot, args.title)
        print(f"wrote {args.plot}")
    return 0


def defaults_yaml() -> str:
    """The default configuration as YAML, one key per config field (config/experiment.yaml)."""
    import yaml

    header = ("# reach-rl experiment defaults: one section per config dataclass, one key per\n"
              "# field (reach_rl_ros/config/components.py documents each). Regenerate with\n"
              "#   python -m reach_rl_ros.cli defaults > config/experiment.yaml\n")
    return header + yaml.safe_dump(ExperimentConfig().to_dict(), sort_keys=False,
                                   default_flow_style=False)


DEMO_TARGET_KEY = 11
"""Spawn key of the seed's stream for ``reach-rl demo --any-target``'s targets."""


def demo_targets(count: int, seed: int) -> list[list[float]]:
    """``count`` targets for ``reach-rl demo --any-target``: reachable hands of the ARMAR-III
    arm drawn from ``seed``, at least 0.25 m from the hand at the start (as generalize's)."""
    from reach_rl_ros.experiments.generalize import reachable_hands

    env = make_env(ExperimentConfig(env="armar3"))
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(DEMO_TARGET_KEY,)))
    hands = reachable_hands(env, count, rng, GeneralizeConfig().min_start_distance)
    return [[round(float(v), 4) for v in hand] for hand in hands]


def cmd_demo(args: argparse.Namespace) -> int:
    """The ROS graph (arm_sim, kinematics, learner) in one process on the simulated arm."""
    from reach_rl_ros.demo import run_demo

    if args.trials < 1:
        raise ConfigError(f"--trials must be at least 1, got {args.trials}")
    target = _floats(args.target, 3, "--target")
    out = Path(args.out)
    print(f"reach-rl demo: ARMAR-III right arm over ROS 2, target {target} m, "
          f"{args.trials} trials, output in {out}/", flush=True)
    if not 0 <= args.coached_trials < args.trials:
        raise ConfigError(f"--coached-trials must be in [0, --trials), got "
                          f"{args.coached_trials}")
    if not 1 <= args.any_target <= 1000:
        raise ConfigError(f"--any-target must be in [1, 1000], got {args.any_target}")
    next_targets = demo_targets(args.any_target - 1, args.seed) if args.any_target > 1 else []
    summary = run_demo(out, args.trials, args.seed, target, args.timeout,
                       max_joint_speed=args.max_joint_speed, quiet=args.quiet,
                       real_time_factor=args.real_time_factor,
                       coached_trials=args.coached_trials, next_targets=next_targets)
    done = (f"{summary['trials_done']} trials in {summary['seconds']:.0f} s "
            f"({summary['arm_commands_per_second']:.0f} arm commands/s)")
    if "targets" in summary:  # the last 10 trials span targets: per target below
        print(done)
    else:
        print(f"{done}; last 10 trials: {100 * summary['reached_last_10']:.0f} % reached, "
              f"{summary['mean_steps_reached_last_10']:.1f} steps "
              f"(shortest path {summary['optimal_steps']:.1f})")
    if "targets" in summary:
        later = summary["targets"]["first_trial_reached_after_the_first_target"]
        rows = summary["targets"]["per_target"]
        print(f"{len(rows)} targets (target_mode field): the first trial reached "
              + ("" if later is None else f"{100 * later:.0f} % of the targets after the "
                 "first; ")
              + "first trials " + ", ".join(
                  f"{r['first_steps']}{'' if r['first_reached'] else ' (limit)'}"
                  for r in rows) + " steps")
    print(f"wrote {out / 'weights.npz'}, {out / 'trials.json'}, {out / 'learning_curve.png'}, "
          f"{out / 'params.yaml'}")
    if not summary["finished"]:
        print(f"reach-rl demo: only {summary['trials_done']} of {args.trials} trials within "
              f"--timeout {args.timeout:g} s", file=sys.stderr)
        return 1
    return 0


def cmd_coach_experiment(args: argparse.Namespace) -> int:
    """The report's protocol: teacher, coaching variants, coach-free phase, over repeats."""
    from reach_rl_ros.coaching.protocol import VARIANTS, coaching_defaults, run_coach_experiment
    from reach_rl_ros.config.coaching import CoachingConfig

    config = coaching_defaults(args.env)
    coaching = CoachingConfig()
    overrides: dict[str, Any] = {}
    for item in args.set or []:
        if "=" not in item:
            raise ConfigError(f"--set takes key=value, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        if key.startswith("coaching."):  # the protocol's flat settings (CoachingConfig.to_dict)
            name = key.removeprefix("coaching.")
            if name not in coaching.to_dict():
                raise ConfigError(f"unknown setting {key!r}")
            coaching = CoachingConfig.from_dict({**coaching.to_dict(),
                                                 name: parse_value(value)})
        else:
            overrides[key] = parse_value(value)
    if args.release_reward is not None:  # the option wins over --set coaching.release_reward
        coaching = dataclasses.replace(coaching, release_reward=args.release_reward)
    for name in ("repeats", "seed"):
        if getattr(args, name) is not None:
            overrides[f"protocol.{name}"] = getattr(args, name)
    config = config.with_overrides(overrides)
    variants = tuple(args.variant) if args.variant else (*VARIANTS, "none")
    bar = _progress(config.protocol.repeats, "repeats", args.quiet)
    result = run_coach_experiment(config, coaching, variants,
                                  progress=bar.update if bar else None,
                                  backend=backend_from_args(args))
    if bar:
        bar.close()
    summary = result["summary"]
    teacher = summary["teacher"]
    print(f"{args.env}, {config.protocol.repeats} repeats; teacher (last 10 of "
          f"{coaching.teacher_trials} trials): {100 * teacher['success_last_10']:.0f} % reached, "
          f"{teacher['steps_last_10_mean']:.1f} steps; shortest path "
          f"{summary['optimal_steps']:.1f} steps; reward: teacher {config.reward.structure}, "
          f"learner {coaching.learner_reward(config.reward).structure}")
    for v in variants:
        s = summary[v]
        print(f"{v:14s} convergence trial median {s['convergence_trial_median']:.0f} "
              f"(IQR {s['convergence_trial_quartiles'][0]:.0f}–"
              f"{s['convergence_trial_quartiles'][1]:.0f}), within 2: "
              f"{100 * s['converged_within_2']:.0f} %, success after release "
              f"{100 * s['success_rate_after_release']:.1f} %, steps "
              f"{_cell(s['steps_after_release_mean'], '.1f')} ± "
              f"{_cell(s['steps_after_release_sd'], '.1f')}")
    if args.out:
        write_json(args.out, result)
        print(f"wrote {args.out}")
    return 0


def cmd_generalize(args: argparse.Namespace) -> int:
    """Learn some targets on one field over posture and target, then held-out ones."""
    from reach_rl_ros.config import KernelConfig
    from reach_rl_ros.experiments.generalize import learners, run_generalization

    overrides: dict[str, Any] = {"env": args.env}
    for item in args.set or []:
        if "=" not in item:
            raise ConfigError(f"--set takes key=value, got {item!r}")
        key, value = (part.strip() for part in item.split("=", 1))
        overrides[key] = parse_value(value)
    config = ExperimentConfig().with_overrides(overrides)
    if args.seeds < 1:
        raise ConfigError(f"--seeds must be at least 1, got {args.seeds}")
    field = KernelConfig(count=args.field_kernels,
                         diameter_min=args.field_diameters[0],
                         diameter_max=args.field_diameters[1])
    gen = GeneralizeConfig(train_targets=args.train_targets,
                           trials_per_target=args.trials_per_target,
                           test_targets=args.test_targets, test_trials=args.test_trials,
                           field=field, coach_below_familiarity=args.coach_below_familiarity,
                           nearest_trained=args.nearest_trained,
                           memory_cell=args.memory_cell,
                           memory_touch_share=args.memory_touch_share,
                           memory_plans=args.memory_plans,
                           memory_feasibility=args.memory_feasibility)
    if args.plot and args.plot_learner not in learners(config, gen):
        raise ConfigError(f"--plot-learner {args.plot_learner}: a {config.env} run of these "
                          f"options writes rows of {', '.join(learners(config, gen))}")
    seeds = list(range(args.seed, args.seed + args.seeds))
    bar = _progress(len(seeds), "seeds", args.quiet)
    result = run_generalization(config, gen, seeds, backend_from_args(args),
                                bar.update if bar else None)
    if bar:
        bar.close()
    s = result["summary"]

    def line(label: str, part: dict[str, Any]) -> str:
        ratio = part["first_trial_steps_over_optimal"]
        return (f"{label}: first trial reached {100 * part['first_trial_success']:.1f} %, "
                f"{'n/a' if ratio is None else f'{ratio:.2f}'} x the shortest path on average "
                f"(within 1.5 x: {100 * part['first_trial_within_1_5_optimal']:.1f} %); "
                f"all {gen.test_trials} test trials {100 * part['test_success']:.1f} %")

    print(f"{args.env}: {len(seeds)} seeds x {gen.test_targets} held-out targets, after "
          f"{gen.train_targets} training targets x {gen.trials_per_target} trials; field of "
          f"{field.count} kernels, {s['memory_bytes'] / 1e6:.1f} MB")
    print(line("field over posture and target", s))
    print(line("per-target learner, from zero", s["per_target"]))
    for key, label in (("field_remembered", "the field, led by its memory of postures"),
                       ("coach_alone", "natural-posture coach alone"),
                       ("coached_from_zero", "coach leads, from zero"),
                       ("field_coached", "coach leads, from the field"),
                       ("field_coached_where_unknown", "coach leads where familiarity < "
                        f"{gen.coach_below_familiarity:g}"),
                       ("remembered_else_coached", "memory leads where it knows, else the "
                        "coach where familiarity is low (the node's rule)"),
                       ("nearest_trained", "per-target learner from the nearest trained")):
        if key in s:
            print(line(label, s[key]))
    if args.out:
        write_json(args.out, result)
        print(f"wrote {args.out}")
    if args.plot:
        from reach_rl_ros.experiments.plots import plot_generalization

        plot_generalization(result, args.plot, args.plot_learner)
        print(f"wrote {args.plot}")
    return 0


def cmd_coach_figures(args: argparse.Namespace) -> int:
    """The report's Figs. 3 and 4 for one repeat (seeded), from a fresh run with weights."""
    from reach_rl_ros.coaching.protocol import (
        VARIANTS,
        CoachingConfig,
        arena_defaults,
        expected_deltas,
        run_repeat,
    )
    from reach_rl_ros.experiments.plots import plot_coaching_repeat

    config = arena_defaults().with_overrides({"protocol.seed": args.seed})
    repeat = run_repeat(config, CoachingConfig(), args.repeat, (*VARIANTS, "none"),
                        keep_weights=True)
    for path in plot_coaching_repeat(repeat, config, list(VARIANTS), args.out,
                                     expected_deltas):
        print(f"wrote {path}")
    for v in (*VARIANTS, "none"):
        free = repeat["variants"][v]["free"]
        print(f"{v:14s} steps after release: "
              + " ".join(f"{t['steps']}{'' if t['reached'] else 'x'}" for t in free))
    return 0


def cmd_defaults(args: argparse.Namespace) -> int:
    sys.stdout.write(defaults_yaml())
    return 0


GENERALIZE = GeneralizeConfig()
"""`reach-rl generalize`'s defaults."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reach-rl", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    exp = sub.add_parser("experiment", help="one condition of the paper's protocol")
    _add_condition_options(exp)
    _add_backend_options(exp)
    exp.add_argument("--out", help="write the JSON result here")
    exp.add_argument("--oracle", action="store_true",
                     help="also run the noisy straight-line oracle")
    exp.add_argument("--trace", action="store_true",
                     help="record the postures of repeat 0 in every trial")
    exp.set_defaults(func=cmd_experiment)
    sw = sub.add_parser("sweep", help="the conditions of one of the paper's figures")
    _add_condition_options(sw)
    _add_backend_options(sw)
    sw.add_argument("--figure", choices=[*FIGURES, "all"])
    sw.add_argument("--grid", action="append", metavar="KEY=V1,V2",
                    help="sweep a config field over values (repeatable: cartesian product; "
                         "separate list values with |, e.g. paper_arm.target=0,1,1|1,0,1)")
    sw.add_argument("--vary", action="append", metavar="KEY=V1,V2",
                    help="change one config field at a time from the base (repeatable)")
    sw.add_argument("--name", help="name of a --grid sweep's files (default grid)")
    sw.add_argument("--resume", action="store_true",
                    help="reuse result files of identical conditions from an earlier run")
    sw.add_argument("--out-dir", dest="out_dir", default="results")
    sw.set_defaults(func=cmd_sweep)
    tk = sub.add_parser("task", help="shortest path and straight-line oracle of a task")
    _add_condition_options(tk)
    tk.set_defaults(func=cmd_task)
    pl = sub.add_parser("plot", help="figures from result files")
    pl.add_argument("files", nargs="+")
    pl.add_argument("--out")
    pl.add_argument("--repeat", type=int, default=0, help="which repeat's trials to draw")
    pl.add_argument("--repeats", help="several repeats, one panel each (Fig. 4), e.g. 0,7,37")
    pl.add_argument("--hand-paths", dest="hand_paths", nargs="?", const="auto",
                    metavar="TRIALS", help="armar3 results made with --trace: the hand's path "
                    "in 3-D for some trials (1-based, e.g. 1,3,20,120; default: a few)")
    pl.set_defaults(func=cmd_plot)
    ta = sub.add_parser("table", help="Markdown table of sweep index files")
    ta.add_argument("files", nargs="+")
    ta.set_defaults(func=cmd_table)
    ar = sub.add_parser("archetypes", help="count Fig. 4's archetypes (quick, delayed, "
                        "intermittent, bad, falling back) over the repeats of result files")
    ar.add_argument("files", nargs="+",
                    help="experiment or per-condition sweep result files")
    ar.add_argument("--label", action="append",
                    help="a file's row label, in the files' order (repeatable; default: "
                         "folder/name of the file)")
    ar.add_argument("--good-factor", dest="good_factor", type=float, default=2.0,
                    help="a good trial reaches the goal within this × optimal_steps")
    ar.add_argument("--plot", help="also draw the counts as a bar chart (PNG)")
    ar.add_argument("--title", default="", help="the chart's title")
    ar.set_defaults(func=cmd_archetypes)
    ce = sub.add_parser("coach-experiment", help="the coaching report's protocol, with "
                        "statistics over repeats")
    ce.add_argument("--variant", action="append",
                    choices=["euclidean", "directional", "no_recurrence", "none"],
                    help="repeatable; default: all three and none (no coaching)")
    ce.add_argument("--env", choices=list(ENVIRONMENTS), default="arena2d")
    ce.add_argument("--repeats", type=int, default=None)
    ce.add_argument("--seed", type=int, default=None)
    ce.add_argument("--jobs", type=int, default=None,
                    help="worker processes (default: this machine's cores, at most 8); with "
                         "--backend ray, the local instance's CPUs (default: all)")
    _add_backend_options(ce)
    ce.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="any config field, or coaching.<field> (e.g. coaching.punish_units="
                         "teacher)")
    ce.add_argument("--release-reward", dest="release_reward", choices=list(REWARD_STRUCTURES),
                    default=None, metavar="STRUCTURE",
                    help="the reward structure the learner learns by, coached and after the "
                         "release (coaching.release_reward; one of "
                         f"{', '.join(REWARD_STRUCTURES)}); the teacher learns with "
                         "reward.structure (default: the same for both)")
    ce.add_argument("--out", help="write the JSON result here")
    ce.add_argument("--quiet", action="store_true", help="no progress bar")
    ce.set_defaults(func=cmd_coach_experiment)
    ge = sub.add_parser("generalize", help="learn some targets, then reach held-out ones "
                        "never trained on (a field over posture and target)")
    ge.add_argument("--env", choices=["paper-arm", "armar3"], default="armar3")
    ge.add_argument("--seed", type=int, default=0, help="the first seed")
    ge.add_argument("--seeds", type=int, default=20, help="how many seeds (runs)")
    ge.add_argument("--train-targets", dest="train_targets", type=int,
                    default=GENERALIZE.train_targets)
    ge.add_argument("--trials-per-target", dest="trials_per_target", type=int,
                    default=GENERALIZE.trials_per_target)
    ge.add_argument("--test-targets", dest="test_targets", type=int,
                    default=GENERALIZE.test_targets, help="held-out targets per seed")
    ge.add_argument("--test-trials", dest="test_trials", type=int,
                    default=GENERALIZE.test_trials,
                    help="trials on each held-out target (the first is the one that counts)")
    ge.add_argument("--field-kernels", dest="field_kernels", type=int,
                    default=GENERALIZE.field.count)
    ge.add_argument("--field-diameters", dest="field_diameters", type=float, nargs=2,
                    metavar=("MIN", "MAX"),
                    default=[GENERALIZE.field.diameter_min, GENERALIZE.field.diameter_max],
                    help="kernel diameters of the field (units)")
    ge.add_argument("--nearest-trained", dest="nearest_trained", action="store_true",
                    help="also the second candidate: per-target learners trained on the "
                         "training targets, each held-out target from the nearest one's "
                         "weights")
    ge.add_argument("--coach-below-familiarity", dest="coach_below_familiarity", type=float,
                    default=GENERALIZE.coach_below_familiarity, metavar="SHARE",
                    help="field_coached_where_unknown: the coach leads a first trial where the "
                         "field's familiarity with the target is below this (armar3)")
    ge.add_argument("--memory-cell", dest="memory_cell", type=float,
                    default=GENERALIZE.memory_cell, metavar="SHARE",
                    help="field_remembered: the posture memory's cell, a share of the target "
                         "radius")
    ge.add_argument("--memory-touch-share", dest="memory_touch_share", type=float,
                    default=GENERALIZE.memory_touch_share, metavar="SHARE",
                    help="field_remembered: a remembered hand touches a target within this "
                         "share of the target radius")
    ge.add_argument("--no-memory-plan", dest="memory_plans", action="store_false",
                    help="field_remembered: lead straight to the remembered touching posture, "
                         "without planning a nearer one from a hand model fitted to the memory")
    ge.add_argument("--no-memory-feasibility", dest="memory_feasibility", action="store_false",
                    help="field_remembered: plan without asking the environment which postures "
                         "the arm can take (its joint limits), as the learner node over ROS")
    ge.add_argument("--jobs", type=int, default=None, help="worker processes (default: this "
                    "machine's cores, at most 8)")
    _add_backend_options(ge)
    ge.add_argument("--set", action="append", metavar="KEY=VALUE",
                    help="any experiment config field (the learner's, e.g. learning.discount=0)")
    ge.add_argument("--out", help="write the JSON result here")
    ge.add_argument("--plot", help="draw the held-out targets in the workspace (PNG)")
    ge.add_argument("--plot-learner", dest="plot_learner", default="field", metavar="LEARNER",
                    help="whose first trials the figure colours: a learner of the JSON's rows, "
                         "e.g. field_remembered (default: field, the field alone)")
    ge.add_argument("--quiet", action="store_true", help="no progress bar")
    ge.set_defaults(func=cmd_generalize)
    cf = sub.add_parser("coach-figures", help="the report's Figs. 3 and 4 (vector fields) "
                        "for one seeded repeat in the arena")
    cf.add_argument("--seed", type=int, default=0)
    cf.add_argument("--repeat", type=int, default=0)
    cf.add_argument("--out", default="results/coach_figures", help="output folder")
    cf.set_defaults(func=cmd_coach_figures)
    dm = sub.add_parser("demo", help="the ROS 2 graph learning to reach on the simulated "
                        "ARMAR-III arm (the main job)")
    dm.add_argument("--trials", type=int, default=30)
    dm.add_argument("--seed", type=int, default=0)
    dm.add_argument("--target", default=",".join(f"{v:g}" for v in Armar3Config().target),
                    help="target centre x,y,z in base_link (metres; REP 103: x forward, "
                         "y left, z up)")
    dm.add_argument("--out", default="results/demo", help="output folder")
    dm.add_argument("--timeout", type=float, default=900.0, help="seconds before giving up")
    dm.add_argument("--max-joint-speed", dest="max_joint_speed", type=float, default=0.0,
                    help="arm_sim's joint speed cap below the URDF velocity limits (rad/s; "
                         "0: the URDF limits)")
    dm.add_argument("--real-time-factor", dest="real_time_factor", type=float, default=10.0,
                    help="fast simulation: arm_sim publishes /clock this many times faster "
                         "than wall time, every node uses sim time (0: wall time)")
    dm.add_argument("--quiet", action="store_true", help="no line per trial")
    dm.add_argument("--coached-trials", dest="coached_trials", type=int, default=0,
                    help="start the coach node too: the first N trials follow its "
                         "natural-posture steps (the learner's coached mode), then alone")
    dm.add_argument("--any-target", dest="any_target", type=int, default=1,
                    help="K > 1: the learner in target_mode field, K targets in turn (the "
                         "first --target, the others drawn from --seed over the reachable "
                         "workspace), --trials trials each")
    dm.set_defaults(func=cmd_demo)
    de = sub.add_parser("defaults", help="print the default configuration as YAML")
    de.set_defaults(func=cmd_defaults)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ConfigError as exc:
        print(f"reach-rl: invalid configuration: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"reach-rl: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""Figures in the paper's form, drawn from result files (matplotlib, Agg backend)."""

from __future__ import annotations

import json
import textwrap
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (imported on first use: matplotlib is optional)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trial_bars(ax: Any, steps: np.ndarray, reached: np.ndarray, train_trials: int | None,
               title: str) -> None:
    """Fig. 4: steps per trial, black where the goal was reached, grey where the limit ran out."""
    trials = np.arange(1, steps.size + 1)
    colours = np.where(reached, "black", "0.7")
    ax.bar(trials, steps, width=0.85, color=colours)
    ax.set_yscale("log")
    ax.set_ylim(5, max(20.0, float(np.max(steps)) * 1.6))
    if train_trials is not None:
        ax.axvline(train_trials + 0.5, color="tab:red", lw=1, ls="--")
        ax.text(train_trials + 1, ax.get_ylim()[1] * 0.6, "test →", color="tab:red",
                fontsize=8)
    ax.set_xlabel("trial")
    ax.set_ylabel("steps (log)")
    ax.set_title(title, fontsize=10)


def plot_experiment(result: dict[str, Any], out: str, repeat: int = 0) -> None:
    plt = pyplot()
    runs = result["runs"]
    if not 0 <= repeat < len(runs):
        raise ValueError(f"repeat {repeat} not in the file (it has {len(runs)})")
    train = result["config"]["protocol"]["train_trials"]
    steps = np.array([[t["steps"] for t in run["trials"]] for run in runs], dtype=float)
    reached = np.array([[t["reached"] for t in run["trials"]] for run in runs])
    s = result["summary"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.6), gridspec_kw={"width_ratios": [3, 2]})
    trial_bars(a, steps[repeat], reached[repeat], train, f"repeat {repeat}: steps per trial")
    ok = np.where(reached, steps, np.nan)
    trials = np.arange(1, steps.shape[1] + 1)
    with warnings.catch_warnings():  # trials nobody reached are all-NaN columns: left blank
        warnings.simplefilter("ignore", RuntimeWarning)
        median = np.nanmedian(ok, axis=0) if np.isfinite(ok).any() else np.full(trials.size,
                                                                               np.nan)
        lo, hi = np.nanpercentile(ok, [25, 75], axis=0)
    b.fill_between(trials, lo, hi, color="0.85", label="25–75 % (successful trials)")
    b.plot(trials, median, color="black", lw=1.2, label="median steps")
    b.axhline(s["optimal_steps"], color="tab:blue", ls=":", label="optimal_steps")
    b.set_yscale("log")
    b.set_ylim(5, None)
    b.set_ylabel("steps (log)")
    rate = b.twinx()
    rate.plot(trials, 100 * reached.mean(axis=0), color="tab:green", lw=1)
    rate.set_ylim(0, 105)
    rate.set_ylabel("repeats reaching the goal (%)", color="tab:green")
    b.axvline(train + 0.5, color="tab:red", lw=1, ls="--")
    b.set_xlabel("trial")
    b.set_title(f"all {len(runs)} repeats", fontsize=10)
    b.legend(fontsize=7, loc="lower left")
    cfg = result["config"]["reward"]
    fig.suptitle(f"reward {cfg['structure']}, punishment {cfg['punishment_max']:g}: test "
                 f"{s['test_mean_steps']:.1f} steps (optimal {s['optimal_steps']:.1f}), "
                 f"{100 * s['test_success_rate']:.1f} % success", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def panel_letter(i: int) -> str:
    """A, B, …, Z, then AA, AB, …: the paper's panel labels."""
    letters = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        letters = chr(ord("A") + r) + letters
    return letters


def plot_gallery(result: dict[str, Any], out: str, repeats: list[int]) -> None:
    """Fig. 4: per-trial bars of several repeats of one condition, one panel each."""
    plt = pyplot()
    runs = result["runs"]
    train = result["config"]["protocol"]["train_trials"]
    fig, axes = plt.subplots(len(repeats), 1, figsize=(10, 1.9 * len(repeats)), sharex=True,
                             squeeze=False)
    for i, (ax, repeat) in enumerate(zip(axes[:, 0], repeats)):
        if not 0 <= repeat < len(runs):
            raise ValueError(f"repeat {repeat} not in the file (it has {len(runs)})")
        trials = runs[repeat]["trials"]
        steps = np.array([t["steps"] for t in trials], dtype=float)
        reached = np.array([t["reached"] for t in trials])
        test = steps[train:][reached[train:]]
        trial_bars(ax, steps, reached, train,
                   f"repeat {repeat}: test mean {test.mean():.1f} steps, "
                   f"{100 * reached[train:].mean():.0f} % reached" if test.size
                   else f"repeat {repeat}: no test trial reached")
        ax.axhline(result["summary"]["optimal_steps"], color="tab:blue", ls=":", lw=1)
        ax.set_xlabel("")
        ax.text(-0.07, 1.02, panel_letter(i), transform=ax.transAxes, fontsize=12,
                fontweight="bold", va="bottom", ha="left")
    axes[-1, 0].set_xlabel("trial")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_sweep(index: dict[str, Any], out: str) -> None:
    """Figs. 5/6: mean test steps ± sd, and test success %, one bar per condition."""
    plt = pyplot()
    conds = index["conditions"]
    labels = [c["label"] for c in conds]
    mean = np.array([c["summary"]["test_mean_steps"] for c in conds], dtype=float)
    sd = np.array([c["summary"]["test_steps_sd"] for c in conds], dtype=float)
    succ = np.array([100 * c["summary"]["test_success_rate"] for c in conds], dtype=float)
    optimal = np.array([c["summary"]["optimal_steps"] for c in conds], dtype=float)
    x = np.arange(len(conds))
    fig, (a, b) = plt.subplots(1, 2, figsize=(max(7, 1.1 * len(conds) + 3), 3.4))
    a.bar(x, mean, yerr=sd, color="0.45", capsize=3)
    a.plot(x, optimal, "b_", ms=18, mew=2, label="optimal_steps")
    # Like the paper, clip large sd bars to keep the scale, and print their value instead.
    top = 2.5 * np.nanmax(mean) if np.isfinite(mean).any() else 1.0
    a.set_ylim(0, top)
    for xi, m, d in zip(x, mean, sd):
        if np.isfinite(m + d) and m + d > top:
            a.text(xi, 0.93 * top, f"sd {d:.0f}", ha="center", fontsize=7, color="tab:red")
    a.set_ylabel("test steps to goal (mean ± sd)")
    a.set_xticks(x, labels, rotation=30, fontsize=8)
    a.legend(fontsize=7)
    b.bar(x, succ, color="0.45")
    b.set_ylim(0, 100)
    b.set_ylabel("test trials reaching the goal (%)")
    b.set_xticks(x, labels, rotation=30, fontsize=8)
    # Captions are longer than the figure is wide: wrap to about as many characters as fit at
    # 9 pt (≈ 0.075 in. each), so tight_layout makes room for every line.
    width = fig.get_size_inches()[0]
    title = textwrap.fill(f"{index['figure']}: {index['caption']}", int(width / 0.075))
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_hand_paths(result: dict[str, Any], out: str, trials: list[int] | None = None) -> None:
    """The hand's path in 3-D for a few traced trials of an ARMAR-III run (``--trace``), with
    the target sphere and the arm (shoulder, elbow, wrist centre, TCP) at the start and at the
    end of the last trial drawn."""
    from reach_rl_ros.config import ExperimentConfig
    from reach_rl_ros.experiments.protocol import make_env

    if "trace" not in result:
        raise ValueError("no traced trials in this result: run reach-rl experiment --trace")
    config = ExperimentConfig.from_dict(result["config"])
    if config.env != "armar3":
        raise ValueError(f"hand paths in 3-D are drawn for --env armar3, not {config.env}")
    env: Any = make_env(config)
    traced = sorted(int(t) for t in result["trace"])
    if trials is None:
        train = config.protocol.train_trials
        trials = sorted({traced[0], min(traced[-1], 2), min(traced[-1], train - 1), traced[-1]})
    missing = [t for t in trials if str(t) not in result["trace"]]
    if missing:
        raise ValueError(f"trials {missing} were not traced (have {traced[0]}–{traced[-1]})")
    run = {t["trial"] - 1: t for t in result["runs"][0]["trials"]}  # trace keys are 0-based
    plt = pyplot()
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, len(trials)))
    last_posture = None
    for colour, t in zip(colours, trials):
        postures = np.asarray(result["trace"][str(t)], dtype=float)
        hands = env.hand(postures)
        record = run[t]
        ok = record["reached"]
        ax.plot(hands[:, 0], hands[:, 1], hands[:, 2], "-o", ms=2.5, lw=1.2, color=colour,
                label=f"trial {t + 1}: {record['steps']} steps"
                      f"{'' if ok else ' (limit ran out)'}")
        last_posture = postures[-1]
    kin = env.kinematics
    for posture, style in ((env.start, "k-"), (last_posture, "k--")):
        state = kin.forward(env.joints(posture[None])[0])
        chain = np.array([state.shoulder, state.elbow, state.wrist, state.tcp_position])
        ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], style, lw=2.5, alpha=0.6)
        ax.scatter(*chain[:3].T, color="k", s=12)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    sphere = env.target[:, None, None] + env.radius * np.array(
        [np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    ax.plot_wireframe(*sphere, color="tab:red", lw=0.4, alpha=0.5)
    ax.set_xlabel("x (m, forward)")
    ax.set_ylabel("y (m, left)")
    ax.set_zlabel("z (m, up)")
    ax.set_box_aspect((1, 1, 1))
    centre = (env.target + kin.shoulder) / 2
    half = 0.45
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.locator_params(axis="y", nbins=6)  # negative tick labels are wide
    ax.view_init(elev=18, azim=-150)  # from the front right, as before the REP 103 frame
    ax.set_title("ARMAR-III right arm: hand paths while learning (solid arm: start, "
                 "dashed: end of the last trial)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_file(path: str, out: str, repeat: int = 0, gallery: list[int] | None = None,
              paths: list[int] | None = None, draw_paths: bool = False) -> None:
    data = json.loads(Path(path).read_text())
    schema = data.get("schema", "")
    if schema.startswith("reach_rl_ros.coach_experiment"):
        plot_coach_summary(data, out)
    elif schema.startswith("reach_rl_ros.experiment/") and draw_paths:
        plot_hand_paths(data, out, paths)
    elif schema.startswith("reach_rl_ros.experiment/") and gallery:
        plot_gallery(data, out, gallery)
    elif schema.startswith("reach_rl_ros.experiment/"):
        plot_experiment(data, out, repeat)
    elif schema.startswith("reach_rl_ros.sweep"):
        plot_sweep(data, out)
    else:
        raise ValueError(f"{path}: not a reach-rl result file (schema {schema!r})")



# -- coaching (the report's Figs. 3 and 4, and a summary over repeats) ---------------------

ExpectedDeltas = Callable[[np.ndarray, np.ndarray, np.ndarray, Any],
                          tuple[np.ndarray, np.ndarray]]
"""(centers, weights, states, kernel config) → (Δ per state, developed per state)."""

_VARIANT_TITLES = {"euclidean": "Euclidean punishment", "directional": "direction-wise",
                   "no_recurrence": "no recurrence", "none": "no coaching"}


def _field(ax: Any, centers: np.ndarray, weights: np.ndarray, kernels: Any, arena: Any,
           title: str, expected_deltas: ExpectedDeltas, grid: int = 21) -> None:
    """Arrows of the policy's direction on a grid; dots where it has not developed."""
    ticks = np.linspace(250, 9750, grid)
    xs, ys = np.meshgrid(ticks, ticks)
    states = np.column_stack([xs.ravel(), ys.ravel()])
    field, developed = expected_deltas(centers, weights, states, kernels)
    norms = np.linalg.norm(field, axis=1)
    unit = field / np.maximum(norms, 1e-12)[:, None]
    ok = developed & (norms > 0)
    ax.quiver(states[ok, 0], states[ok, 1], unit[ok, 0], unit[ok, 1], angles="xy",
              scale_units="xy", scale=1 / 330, width=0.004, color="black")
    ax.plot(states[~ok, 0], states[~ok, 1], ".", color="0.6", ms=3)
    cx, cy = arena.goal_centre
    half = arena.goal_side / 2
    ax.add_patch(_rect(cx - half, cy - half, arena.goal_side))
    ax.plot(*arena.start, "o", color="tab:blue", ms=6)
    ax.set_xlim(0, 10000)
    ax.set_ylim(0, 10000)
    ax.set_aspect("equal")
    ax.set_xticks([0, 5000, 10000])
    ax.set_yticks([0, 5000, 10000])
    ax.set_xlabel("x (arena units)", fontsize=8)
    ax.set_ylabel("y (arena units)", fontsize=8)
    ax.set_title(title, fontsize=9)


def _rect(x: float, y: float, side: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), side, side, fill=False, edgecolor="tab:red", lw=1.5)


def plot_coaching_repeat(repeat: dict[str, Any], config: Any, variants: list[str],
                         out_dir: str, expected_deltas: ExpectedDeltas) -> list[str]:
    """Fig. 3 (the teacher's field) and Fig. 4 A–I (fields after coaching, steps after the
    release, fields after the coach-free trials) for one repeat run with its weights.

    ``expected_deltas`` is the policy's field, given by the caller
    (:func:`reach_rl_ros.coaching.protocol.expected_deltas`): coaching is a layer above
    experiments, so this module does not import it."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    weights = repeat["weights"]
    fig, ax = plt.subplots(figsize=(4.2, 4.2))
    _field(ax, *weights["teacher"], config.kernels, config.arena,
           "teacher (start: blue, goal: red; dots: undeveloped)", expected_deltas)
    fig.tight_layout()
    fig3 = out / "coach_fig3_teacher.png"
    fig.savefig(fig3, dpi=120)
    plt.close(fig)
    coached = [v for v in variants if v != "none"]
    fig, axes = plt.subplots(3, len(coached), figsize=(3.6 * len(coached), 10.5),
                             squeeze=False)
    for col, v in enumerate(coached):
        _field(axes[0, col], *weights[f"{v}/coached"], config.kernels, config.arena,
               f"{_VARIANT_TITLES[v]}: after coaching", expected_deltas)
        free = repeat["variants"][v]["free"]
        steps = np.array([t["steps"] for t in free])
        reached = np.array([t["reached"] for t in free])
        trial_bars(axes[1, col], steps, reached, None,
                   f"{_VARIANT_TITLES[v]}: steps after release")
        _field(axes[2, col], *weights[f"{v}/free"], config.kernels, config.arena,
               f"{_VARIANT_TITLES[v]}: after {len(free)} coach-free trials", expected_deltas)
    fig.tight_layout()
    fig4 = out / "coach_fig4.png"
    fig.savefig(fig4, dpi=110)
    plt.close(fig)
    return [str(fig3), str(fig4)]


def plot_coach_summary(result: dict[str, Any], out: str) -> None:
    """Over all repeats: success and median steps per coach-free trial, per variant."""
    plt = pyplot()
    summary = result["summary"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for v in result["variants"]:
        s = summary[v]
        trials = np.arange(1, len(s["success_per_trial"]) + 1)
        label = (f"{_VARIANT_TITLES[v]} (within 2: {100 * s['converged_within_2']:.0f} %)")
        a.plot(trials, 100 * np.array(s["success_per_trial"]), "-o", ms=3, label=label)
        b.plot(trials, s["median_steps_per_trial"], "-o", ms=3, label=_VARIANT_TITLES[v])
    b.axhline(summary["optimal_steps"], color="0.4", ls=":", lw=1)
    a.set_ylabel("repeats reaching the goal (%)")
    b.set_ylabel("median steps (failed trials at 300)")
    b.set_yscale("log")
    from matplotlib.ticker import MaxNLocator

    for ax in (a, b):
        ax.set_xlabel("coach-free trial")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    a.legend(fontsize=8)
    n = summary[result["variants"][0]]["repeats"]
    fig.suptitle(f"Coaching in the 2-D arena, {n} repeats: after the release", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


RATIO_CAP = 3.0
"""Path ratios above this share the last colour of the generalisation figure."""


def plot_generalization(result: dict[str, Any], out: str, learner: str = "field") -> None:
    """The held-out targets of a ``reach-rl generalize`` run in the workspace, seen from
    above (x, y) and from the side (x, z): a first trial that reached its target is a dot
    coloured by its path over the shortest, one that did not is a red cross; the training
    targets are small grey dots, the hand at the start a black star."""
    from reach_rl_ros.config import ExperimentConfig
    from reach_rl_ros.experiments.protocol import make_env

    config = ExperimentConfig.from_dict(result["config"]["experiment"])
    env: Any = make_env(config)
    start = env.hand(np.asarray(env.start, dtype=float)[None])[0]
    rows = [row for run in result["runs"] for row in run["test"]]
    targets = np.array([row["target"] for row in rows]).reshape(-1, 3)
    reached = np.array([row[learner]["first_reached"] for row in rows], dtype=bool)
    ratio = np.array([row[learner]["first_over_optimal"] for row in rows])
    train = np.array([t for run in result["runs"] for t in run["train_targets"]]).reshape(-1, 3)
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.8))
    shown = None
    # REP 103 on the robot arm; the paper arm's frame is its own
    x, y, z = (("x (m, forward)", "y (m, left)", "z (m, up)") if config.env == "armar3"
               else ("x (m)", "y (m)", "z (m)"))
    for ax, (i, j, names) in zip(axes, ((0, 1, (x, y)), (0, 2, (x, z)))):
        ax.scatter(train[:, i], train[:, j], s=6, color="0.75", label="training targets")
        shown = ax.scatter(targets[reached, i], targets[reached, j], s=22,
                           c=np.minimum(ratio[reached], RATIO_CAP), cmap="viridis",
                           vmin=1.0, vmax=RATIO_CAP, label="held out: reached in trial 1")
        ax.scatter(targets[~reached, i], targets[~reached, j], s=26, marker="x",
                   color="tab:red", label="held out: not reached in trial 1")
        ax.scatter([start[i]], [start[j]], s=90, marker="*", color="k", label="hand at start")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].legend(fontsize=7, loc="best")
    if shown is not None:
        bar = fig.colorbar(shown, ax=list(axes), shrink=0.85)
        bar.set_label(f"first trial's steps / shortest path (capped at {RATIO_CAP:g})")
    s = result["summary"] if learner == "field" else result["summary"][learner]
    gen = result["config"]["generalize"]
    fig.suptitle(textwrap.fill(
        f"{config.env}: {len(rows)} held-out targets ({len(result['runs'])} seeds) after "
        f"{gen['train_targets']} training targets × {gen['trials_per_target']} trials; "
        f"{learner}'s first trial reached {100 * s['first_trial_success']:.1f} %, within "
        f"1.5 × the shortest {100 * s['first_trial_within_1_5_optimal']:.1f} %", 110),
        fontsize=9)
    fig.savefig(out, dpi=120)
    plt.close(fig)

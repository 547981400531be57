"""The learning curves of bench/peers side by side, from its results JSON (matplotlib only):
rolling success and steps per episode against the episode, median over seeds with the
interquartile band, one column per reward the deep learners saw.

    .venv/bin/python -m bench.peers.plot bench/peers/peers.json docs/figures/peers_curves.png
"""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.peers.metrics import SUCCESS_THRESHOLD, SUCCESS_WINDOW, padded, rolling_success

COLOURS = {"kernel": "black", "sac": "tab:red", "ppo": "tab:blue", "td3": "tab:green"}
REWARD_TITLES = {"paper": "deep learners on reward D + punishment (the paper's)",
                 "dense": "deep learners on the dense reward"}


def curve_bands(rows: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, 25th and 75th percentile over runs, per episode; NaN where no run got there."""
    values = padded(rows)
    with warnings.catch_warnings():  # all-NaN columns give NaN, as wanted
        warnings.simplefilter("ignore", RuntimeWarning)
        return (np.nanmedian(values, axis=0), np.nanpercentile(values, 25, axis=0),
                np.nanpercentile(values, 75, axis=0))


def plot_learning_curves(result: dict[str, Any], path: Path) -> None:
    """Draw the figure of ``result`` (the JSON of run_peers) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = result["runs"]
    deep_rewards = [r for r in ("paper", "dense")
                    if any(x["reward"] == r and x["learner"] != "kernel" for x in runs)]
    columns = deep_rewards or ["paper"]
    fig, axes = plt.subplots(2, len(columns), figsize=(6.2 * len(columns), 7.0), squeeze=False,
                             sharex=True)
    for col, reward in enumerate(columns):
        success_ax, steps_ax = axes[0, col], axes[1, col]
        shown = [("kernel", "paper"), *[(name, reward) for name in ("sac", "ppo", "td3")]]
        for learner, run_reward in shown:
            group = [x for x in runs if (x["learner"], x["reward"]) == (learner, run_reward)]
            if not group:
                continue
            colour = COLOURS[learner]
            label = ("kernel (reward D + punishment)" if learner == "kernel"
                     else learner.upper()) + f", {len(group)} seeds"
            success = curve_bands([rolling_success(x["reached"]) for x in group])
            steps = curve_bands([x["steps"] for x in group])
            for ax, (median, low, high) in ((success_ax, success), (steps_ax, steps)):
                episodes = np.arange(1, median.size + 1)
                ax.plot(episodes, median, color=colour, lw=1.6, label=label)
                ax.fill_between(episodes, low, high, color=colour, alpha=0.18, lw=0)
        success_ax.axhline(SUCCESS_THRESHOLD, color="grey", ls="--", lw=1)
        success_ax.set_ylim(-0.03, 1.03)
        success_ax.set_ylabel(f"success, rolling over {SUCCESS_WINDOW} episodes")
        success_ax.set_title(REWARD_TITLES[reward], fontsize=10)
        success_ax.legend(fontsize=8, loc="best")
        steps_ax.axhline(result["optimal_steps"], color="tab:blue", ls=":", lw=1.2)
        steps_ax.text(1, result["optimal_steps"] * 1.08,
                      f"shortest path {result['optimal_steps']:.1f} steps", fontsize=8,
                      color="tab:blue")
        steps_ax.set_yscale("log")
        steps_ax.set_ylabel("steps per episode")
        steps_ax.set_xlabel("episode")
    budget = result["budget"]
    fig.suptitle(f"{result['env']}: median over seeds, band 25–75 %; budget "
                 f"{budget['episodes']} episodes or {budget['env_steps']} env steps; deep "
                 f"learners' episodes truncated at {budget['time_limit']} steps", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("figure", type=Path)
    args = parser.parse_args(argv)
    plot_learning_curves(json.loads(args.results.read_text(encoding="utf-8")), args.figure)


if __name__ == "__main__":
    main()

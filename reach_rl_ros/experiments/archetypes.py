"""The paper's Fig. 4 archetypes, counted: one label per repeat from its trial sequence.

The paper (§3.1, Fig. 4 A–E) shows five kinds of single runs but gives no rule to tell them
apart ("many times transitions between them exist"). We make one, on the per-trial
(steps, reached) sequence of a repeat (training and test trials together, as Fig. 4 draws
them). A trial is *good* when it reached the goal in at most ``good_steps`` steps; a
*converged window* is ``window`` consecutive trials of which at least ``need`` are good; a
*divergent window* (after convergence) is one in which fewer than half are good.

* ``bad``: no converged window starts by trial ``late`` (Fig. 4 D, "badly convergent"), or
  the repeat diverges after converging and never re-converges;
* ``intermittent``: converged, then a divergent window, then converged again
  (Fig. 4 C, "divergence and re-convergence");
* ``falling_back``: converged, no divergent window, but more than ``fall_fraction`` of the
  trials after convergence are not good (Fig. 4 E, "interspersed other, longer trajectories");
* ``quick``: converged by trial ``quick_by`` and stays (Fig. 4 A, "within about 22 trials");
* ``delayed``: converged after trial ``quick_by`` and by ``late`` and stays (Fig. 4 B,
  "≈ 50 trials").

The first rule that applies wins, in the order above.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ARCHETYPES = ("quick", "delayed", "intermittent", "bad", "falling_back")
"""The labels, in the order of the paper's Fig. 4 A–E."""


@dataclass(frozen=True)
class ArchetypeRule:
    """The thresholds of :func:`classify_repeat` (trial numbers are 1-based)."""

    window: int = 10
    need: int = 8
    quick_by: int = 25
    late: int = 80
    fall_fraction: float = 0.15


def converged_from(good: np.ndarray, start: int, rule: ArchetypeRule) -> int | None:
    """The first index ≥ ``start`` that opens a converged window on a good trial (None: none)."""
    for t in range(start, good.size - rule.window + 1):
        if good[t] and good[t:t + rule.window].sum() >= rule.need:
            return t
    return None


def classify_repeat(steps: np.ndarray, reached: np.ndarray, good_steps: float,
                    rule: ArchetypeRule = ArchetypeRule()) -> str:
    """The Fig. 4 archetype of one repeat (one of :data:`ARCHETYPES`).

    ``good_steps`` is what counts as a good trajectory (the CLI uses 2 × optimal_steps,
    about the paper's 13–14 steps); the other thresholds are in ``rule``.
    """
    steps = np.asarray(steps, dtype=float)
    good = np.asarray(reached, dtype=bool) & (steps <= good_steps)
    t0 = converged_from(good, 0, rule)
    if t0 is None or t0 + 1 > rule.late:
        return "bad"
    divergent = None
    for t in range(t0 + 1, good.size - rule.window + 1):
        if 2 * good[t:t + rule.window].sum() < rule.window:
            divergent = t
            break
    if divergent is not None:
        again = converged_from(good, divergent, rule)
        return "intermittent" if again is not None else "bad"
    after = good[t0:]
    if np.mean(~after) > rule.fall_fraction:
        return "falling_back"
    return "quick" if t0 + 1 <= rule.quick_by else "delayed"


def classify_result(result: dict[str, Any], good_factor: float = 2.0,
                    rule: ArchetypeRule = ArchetypeRule()) -> list[str]:
    """The archetype of every repeat of an experiment result (``reach-rl experiment --out``
    or one condition file of a sweep); good = within ``good_factor`` × optimal_steps."""
    good_steps = good_factor * float(result["summary"]["optimal_steps"])
    labels = []
    for run in result["runs"]:
        steps = np.array([t["steps"] for t in run["trials"]], dtype=float)
        reached = np.array([t["reached"] for t in run["trials"]], dtype=bool)
        labels.append(classify_repeat(steps, reached, good_steps, rule))
    return labels


def archetype_counts(labels: list[str]) -> dict[str, int]:
    """Counts per archetype, every archetype present (0 where none), in Fig. 4's order."""
    counted = Counter(labels)
    return {name: int(counted.get(name, 0)) for name in ARCHETYPES}


def count_files(files: dict[str, str], good_factor: float = 2.0) -> dict[str, dict[str, int]]:
    """Archetype counts of each labelled result file (label → counts)."""
    return {label: archetype_counts(classify_result(json.loads(Path(path).read_text()),
                                                    good_factor))
            for label, path in files.items()}


def archetype_table(counts: dict[str, dict[str, int]]) -> str:
    """The counts as the Markdown table the docs quote."""
    lines = ["| condition | repeats | " + " | ".join(
        f"{chr(65 + i)} {a.replace('_', ' ')}" for i, a in enumerate(ARCHETYPES)) + " |",
        "|---|---|" + "---|" * len(ARCHETYPES)]
    for label, c in counts.items():
        lines.append(f"| {label} | {sum(c.values())} | "
                     + " | ".join(str(c[a]) for a in ARCHETYPES) + " |")
    return "\n".join(lines) + "\n"


def plot_archetypes(counts: dict[str, dict[str, int]], out: str, title: str = "") -> None:
    """A bar chart of the counts per archetype, one group of bars per labelled condition."""
    from reach_rl_ros.experiments.plots import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    x = np.arange(len(ARCHETYPES))
    width = 0.8 / max(1, len(counts))
    for i, (label, c) in enumerate(counts.items()):
        bars = ax.bar(x + (i - (len(counts) - 1) / 2) * width, [c[a] for a in ARCHETYPES],
                      width, label=label)
        ax.bar_label(bars, fontsize=8)
    ax.set_xticks(x, [f"{chr(65 + i)}: {a.replace('_', ' ')}" for i, a in enumerate(ARCHETYPES)])
    ax.set_ylabel("repeats")
    ax.set_title(title or "Fig. 4 archetypes counted", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)

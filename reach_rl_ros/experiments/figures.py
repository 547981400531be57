"""The conditions behind each of the paper's statistics figures (Figs. 5 and 6)."""

from __future__ import annotations

from typing import Any

from reach_rl_ros.config import ExperimentConfig

SLOPES = [("1/3", 1 / 3), ("1/4", 1 / 4), ("1/5", 1 / 5), ("1/10", 1 / 10), ("1/20", 1 / 20),
          ("1/50", 1 / 50)]
PUNISHMENTS = [1.0, 5.0, 20.0, 35.0, 50.0, 75.0, 100.0, 0.0]

FIGURES: dict[str, dict[str, Any]] = {
    "fig5ab": {
        "caption": "Touch-only (A) against distance rewards (B, C) and approach-only (D); "
                   "slope 1/4, no constraint punishment.",
        "paper": "A ≈ 10× longer than with vision (sd 218), ≈ 50 % success; distance rewards "
                 "longer and less successful than approach (D).",
    },
    "fig5cd": {
        "caption": "Approach reward D with slopes 1/3 (no touch reward), 1/3, 1/4, 1/5, 1/10, "
                   "1/20, 1/50; touch reward 1; no punishment.",
        "paper": "Steep slopes similar and better than shallow ones; no-touch case among the "
                 "best in convergence but longer.",
    },
    "fig6ab": {
        "caption": "Differential E, approach D, D with constant 0.3, D with punishment for "
                   "moving away; slope 1/4, no constraint punishment.",
        "paper": "Results very similar; D_away slightly better.",
    },
    "fig6cd": {
        "caption": "Approach D with constraint punishment 1, 5, 20, 35, 50, 75, 100, and none.",
        "paper": "Punishment improves speed and success, optimum 35–75, variance drastically "
                 "reduced; D_away + 35: 13–14 steps, ≈ 90 % success.",
    },
    "combined": {
        "caption": "D with punishment for moving away plus constraint punishment 35.",
        "paper": "13–14 steps to goal, around 90 % successful trials.",
    },
}


def _with(base: ExperimentConfig, **reward: Any) -> ExperimentConfig:
    return base.with_overrides({f"reward.{k}": v for k, v in reward.items()})


def figure_conditions(name: str, base: ExperimentConfig) -> list[tuple[str, ExperimentConfig]]:
    """(label, config) for every bar of a figure; everything else is taken from ``base``."""
    if name == "fig5ab":
        return [(s, _with(base, structure=s, slope=0.25, punishment_max=0.0))
                for s in ("A", "B", "C", "D")]
    if name == "fig5cd":
        out = [("1-3_no_touch", _with(base, structure="D", slope=1 / 3, touch_bonus=False,
                                      punishment_max=0.0))]
        out += [(label.replace("/", "-"), _with(base, structure="D", slope=v, punishment_max=0.0))
                for label, v in SLOPES]
        return out
    if name == "fig6ab":
        return [(s, _with(base, structure=s, slope=0.25, punishment_max=0.0))
                for s in ("E", "D", "D_const", "D_away")]
    if name == "fig6cd":
        return [(f"p{p:g}", _with(base, structure="D", slope=0.25, punishment_max=p))
                for p in PUNISHMENTS]
    if name == "combined":
        return [("D_away_p35", _with(base, structure="D_away", slope=0.25, punishment_max=35.0)),
                ("D_p35", _with(base, structure="D", slope=0.25, punishment_max=35.0))]
    raise ValueError(f"unknown figure {name!r}; known: {', '.join(FIGURES)}")

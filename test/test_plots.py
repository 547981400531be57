"""reach_rl_ros.experiments.plots: the figures' titles, labels and ticks (issue 15)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reach_rl_ros.experiments import plots
from reach_rl_ros.experiments.figures import FIGURES


@pytest.fixture
def saved(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures the plot functions save, kept for inspection after they are written."""
    figures: list[Figure] = []
    original = Figure.savefig

    def keep(self: Figure, *args: Any, **kwargs: Any) -> None:
        figures.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def _summary(mean: float = 12.0) -> dict[str, float]:
    return {"test_mean_steps": mean, "test_steps_sd": 5.0, "test_success_rate": 0.97,
            "optimal_steps": 6.7}


def test_sweep_title_fits_inside_the_figure(saved: list[Figure], tmp_path: Path) -> None:
    # fig6ab's caption is the longest; it ran off both sides of the figure before.
    index = {"figure": "fig6ab", "caption": FIGURES["fig6ab"]["caption"],
             "conditions": [{"label": s, "summary": _summary()}
                            for s in ("E", "D", "D_const", "D_away")]}
    plots.plot_sweep(index, str(tmp_path / "fig6ab.png"))
    (fig,) = saved
    renderer = FigureCanvasAgg(fig).get_renderer()  # pyplot closed its own canvas
    title = fig.get_suptitle()
    assert title.replace("\n", " ") == f"fig6ab: {FIGURES['fig6ab']['caption']}"
    box = fig._suptitle.get_window_extent(renderer)  # type: ignore[union-attr]
    frame = fig.bbox
    assert frame.x0 <= box.x0 and box.x1 <= frame.x1, (box, frame)
    assert frame.y0 <= box.y0 and box.y1 <= frame.y1, (box, frame)
    for ax in fig.axes:  # and the panels do not run into it
        assert ax.get_tightbbox(renderer).y1 <= box.y0 + 1


def test_gallery_labels_its_panels_a_to_e(saved: list[Figure], tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    runs = [{"trials": [{"steps": int(s), "reached": bool(s < 200)}
                        for s in rng.integers(8, 300, 30)]} for _ in range(6)]
    result = {"runs": runs, "config": {"protocol": {"train_trials": 10}},
              "summary": _summary()}
    plots.plot_gallery(result, str(tmp_path / "gallery.png"), [5, 0, 3, 1, 2])
    (fig,) = saved
    letters = [[t.get_text() for t in ax.texts if t.get_text() in "ABCDE" and t.get_text()]
               for ax in fig.axes]
    assert letters == [["A"], ["B"], ["C"], ["D"], ["E"]]
    assert [plots.panel_letter(i) for i in (0, 4, 25, 26, 27)] == ["A", "E", "Z", "AA", "AB"]


def test_coaching_field_has_axis_labels() -> None:
    plt = plots.pyplot()
    fig, ax = plt.subplots()
    arena = SimpleNamespace(goal_centre=(7500.0, 7500.0), goal_side=1000.0,
                            start=(1000.0, 5000.0))

    def deltas(centers: Any, weights: Any, states: np.ndarray,
               kernels: Any) -> tuple[np.ndarray, np.ndarray]:
        return np.ones_like(states), np.arange(len(states)) % 2 == 0

    plots._field(ax, np.zeros((1, 2)), np.zeros((1, 4)), None, arena, "field", deltas)
    assert ax.get_xlabel() == "x (arena units)"
    assert ax.get_ylabel() == "y (arena units)"
    plt.close(fig)


@pytest.mark.parametrize("trials", [3, 7, 20, 40])
def test_coach_summary_ticks_whole_trials(saved: list[Figure], tmp_path: Path,
                                          trials: int) -> None:
    variants = ["euclidean", "none"]
    summary: dict[str, Any] = {v: {"success_per_trial": list(np.linspace(0.5, 1.0, trials)),
                                   "median_steps_per_trial": list(np.linspace(60, 20, trials)),
                                   "converged_within_2": 0.8, "repeats": 50}
                               for v in variants}
    summary["optimal_steps"] = 15.8
    plots.plot_coach_summary({"variants": variants, "summary": summary},
                             str(tmp_path / "summary.png"))
    (fig,) = saved
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
        assert ticks, ax.get_xlabel()
        assert all(float(t).is_integer() for t in ticks), ticks

"""reach_rl_ros.experiments.archetypes: the Fig. 4 labels on hand-made trial sequences."""

from __future__ import annotations

import numpy as np
import pytest

from reach_rl_ros.experiments.archetypes import (
    ARCHETYPES,
    ArchetypeRule,
    archetype_counts,
    classify_repeat,
    classify_result,
)

GOOD = 14.0  # good trajectory: reached within 14 steps
N = 120      # 20 training + 100 test trials


def sequence(*parts: tuple[int, float, bool]) -> tuple[np.ndarray, np.ndarray]:
    """(count, steps, reached) blocks, concatenated into one repeat's trials."""
    steps = np.concatenate([np.full(n, s, dtype=float) for n, s, _ in parts])
    reached = np.concatenate([np.full(n, ok, dtype=bool) for n, _, ok in parts])
    assert steps.size == N
    return steps, reached


def test_quick_convergence():
    steps, reached = sequence((5, 300, True), (10, 30, True), (105, 9, True))
    assert classify_repeat(steps, reached, GOOD) == "quick"


def test_quick_ends_at_trial_25_then_delayed():
    # converged from trial 25: still quick; from trial 26: delayed
    assert classify_repeat(*sequence((24, 40, True), (96, 9, True)), GOOD) == "quick"
    assert classify_repeat(*sequence((25, 40, True), (95, 9, True)), GOOD) == "delayed"


def test_delayed_convergence():
    steps, reached = sequence((20, 200, False), (30, 25, True), (70, 10, True))
    assert classify_repeat(steps, reached, GOOD) == "delayed"


def test_intermittent_divergence_and_reconvergence():
    steps, reached = sequence((15, 40, True), (30, 9, True), (10, 60, True), (65, 12, True))
    assert classify_repeat(steps, reached, GOOD) == "intermittent"


def test_divergence_without_reconvergence_is_bad():
    steps, reached = sequence((10, 40, True), (40, 9, True), (70, 300, False))
    assert classify_repeat(steps, reached, GOOD) == "bad"


def test_bad_convergence_never_good_or_too_late():
    # settles on a long path: reached every time, never within 14 steps
    assert classify_repeat(*sequence((120, 22, True)), GOOD) == "bad"
    # converges only at trial 81
    assert classify_repeat(*sequence((80, 40, True), (40, 9, True)), GOOD) == "bad"
    # short but failing (the limit ran out): not good either
    assert classify_repeat(*sequence((120, 9, False)), GOOD) == "bad"


def test_falling_back_onto_longer_trajectories():
    steps = np.full(N, 9.0)
    steps[:10] = 50.0
    steps[12::4] = 30.0  # one longer trajectory in every four after convergence
    reached = np.ones(N, dtype=bool)
    assert classify_repeat(steps, reached, GOOD) == "falling_back"
    # the same with only one in ten longer is a plain quick convergence
    steps = np.full(N, 9.0)
    steps[:10] = 50.0
    steps[15::10] = 30.0
    assert classify_repeat(steps, reached, GOOD) == "quick"


def test_thresholds_come_from_the_rule():
    steps, reached = sequence((30, 40, True), (90, 9, True))
    assert classify_repeat(steps, reached, GOOD) == "delayed"
    assert classify_repeat(steps, reached, GOOD, ArchetypeRule(quick_by=40)) == "quick"
    assert classify_repeat(steps, reached, 50.0) == "quick"  # everything is good


def test_result_file_and_counts():
    steps, reached = sequence((5, 300, True), (115, 9, True))
    run = {"trials": [{"steps": int(s), "reached": bool(r)} for s, r in zip(steps, reached)]}
    result = {"summary": {"optimal_steps": 7.0}, "runs": [run, run]}
    labels = classify_result(result)  # good: ≤ 2 × 7 steps
    assert labels == ["quick", "quick"]
    counts = archetype_counts([*labels, "bad"])
    assert list(counts) == list(ARCHETYPES)
    assert counts == {"quick": 2, "delayed": 0, "intermittent": 0, "bad": 1, "falling_back": 0}


@pytest.mark.parametrize("label", ARCHETYPES)
def test_every_label_is_reachable(label):
    examples = {
        "quick": sequence((120, 9, True)),
        "delayed": sequence((50, 30, True), (70, 9, True)),
        "intermittent": sequence((20, 9, True), (10, 90, False), (90, 9, True)),
        "bad": sequence((120, 90, True)),
        "falling_back": (np.where(np.arange(N) % 5 == 4, 40.0, 9.0), np.ones(N, dtype=bool)),
    }
    assert classify_repeat(*examples[label], GOOD) == label

"""reach_rl_ros.demo (``reach-rl demo``, the main job): the graph in one process, with and
without the coach."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.cli import main as cli_main
from reach_rl_ros.config import Armar3Config
from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.demo import run_demo
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.node_logic.kinematics import NodeArm
from reach_rl_ros.node_logic.learner_loop import drive_in_process

pytestmark = pytest.mark.ros


def test_the_demo_writes_its_outputs_and_the_coach_leads_first(tmp_path: Path) -> None:
    summary = run_demo(tmp_path, 5, 0, Armar3Config().target, timeout_s=120.0, quiet=True,
                       coached_trials=3)
    assert summary["finished"] and summary["trials_done"] == 5
    for name in ("weights.npz", "trials.json", "learning_curve.png", "params.yaml"):
        assert (tmp_path / name).is_file(), name
    trials = json.loads((tmp_path / "trials.json").read_text())["trials"]
    assert [t["phase"] for t in trials] == ["coached"] * 3 + ["learn"] * 2
    assert all(t["reached"] for t in trials[:3])  # the natural-posture coach gets there
    assert "coach:" in (tmp_path / "params.yaml").read_text()


def test_the_limits_change_the_timing_not_the_learning(tmp_path: Path) -> None:
    """Over DDS in fast simulation, the arm streamed within its URDF velocity limits, the
    learner learns trial for trial as the loop driven in-process against an arm that jumps
    (seed 3: its trials need no IK refusals, where the IK and the environment's joint-limit
    test could part): each step ends at the goal, not at a pause on the way."""
    summary = run_demo(tmp_path, 4, 3, Armar3Config().target, timeout_s=120.0, quiet=True)
    assert summary["finished"]
    over_dds = json.loads((tmp_path / "trials.json").read_text())["trials"]
    _, in_process = drive_in_process(LearnerNodeConfig(seed=3), Armar3Arm(Armar3Config()),
                                     np.array(Armar3Config().target), 4)
    assert [(t["steps"], t["reached"], t["retries"]) for t in over_dds] == [
        (r.steps, r.reached, r.retries) for r in in_process]
    assert [t["return"] for t in over_dds] == pytest.approx([r.returns for r in in_process],
                                                            rel=1e-6)


def test_demo_arguments_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["demo", "--trials", "3", "--coached-trials", "3"]) != 0
    assert "--coached-trials" in capsys.readouterr().err
    assert cli_main(["demo", "--any-target", "0"]) != 0
    assert "--any-target" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [8, 12])
def test_any_target_demo_over_topics_is_the_field_learner_in_process(tmp_path: Path,
                                                                      seed: int) -> None:
    """``reach-rl demo --any-target 3``: three targets published in turn over DDS, the
    learner in target_mode field, trial for trial the loop driven in-process with the same
    targets on the kinematics node's own logic (``NodeArm``); every trial result names its
    target, the memory of postures leads where it knows a way, and the later targets start
    from what the field learned (not from zero). (Seed 8: nine trials of 640 steps and 241
    constraint retries, one led by the memory; seed 12: 1130 steps, 106 retries, two led.
    Against the environment's arm, whose IK is seeded by posture and not by the measured
    joints, seeds 0, 8 and 15 parted from DDS in one of their constraint-heavy trials: the
    joints differ within the IK's tolerance, at most 3e-11 rad on seed 0, and the learning
    carries that on until a check goes the other way; through ``NodeArm`` all four seeds
    0, 8, 12 and 15 gave the DDS trials, once each.)"""
    from reach_rl_ros.cli import demo_targets

    first = Armar3Config().target
    later = demo_targets(2, seed)
    summary = run_demo(tmp_path, 3, seed, first, timeout_s=240.0, quiet=True,
                       next_targets=later)
    assert summary["finished"]
    over_dds = json.loads((tmp_path / "trials.json").read_text())["trials"]
    loop, in_process = drive_in_process(
        LearnerNodeConfig(seed=seed, target_mode="field"), NodeArm(),
        np.array(first), 3, next_targets=[np.array(t) for t in later])
    assert [(t["steps"], t["reached"], t["retries"], t["phase"]) for t in over_dds] == [
        (r.steps, r.reached, r.retries, r.phase) for r in in_process]
    assert [t["phase"] for t in over_dds].count("remembered") == {8: 1, 12: 2}[seed]
    names = [t["target"] for t in over_dds]
    assert [len(set(names[k:k + 3])) for k in (0, 3, 6)] == [1, 1, 1]
    assert len(set(names)) == 3 and names[-1] == loop.target_name
    assert loop.field is not None and loop.field.field.familiarity(np.array(later[-1])) > 0
    rows = summary["targets"]["per_target"]
    assert [r["first_steps"] for r in rows] == [t["steps"] for t in over_dds[::3]]
    assert (tmp_path / "weights.npz").is_file()  # the field, saved after every trial

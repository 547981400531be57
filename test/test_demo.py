"""reach_rl_ros.demo (``reach-rl demo``, the main job): the graph in one process, with and
without the coach."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from reach_rl_ros.cli import main as cli_main
from reach_rl_ros.config import Armar3Config
from reach_rl_ros.demo import run_demo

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


def test_demo_arguments_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["demo", "--trials", "3", "--coached-trials", "3"]) != 0
    assert "--coached-trials" in capsys.readouterr().err

"""The reach-rl command: experiment, sweep, plot, defaults, and its errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from reach_rl_ros.cli import defaults_yaml, main
from reach_rl_ros.config import ExperimentConfig

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--repeats", "2", "--train-trials", "3", "--test-trials", "2", "--jobs", "1",
        "--quiet", "--set", "kernels.count=1500", "--set", "path_limit.initial=200"]


def test_experiment_writes_json_and_plot(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    assert main(["experiment", "--reward", "D", "--punishment", "35", *TINY,
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["config"]["reward"]["punishment_max"] == 35.0
    assert data["config"]["kernels"]["count"] == 1500
    assert len(data["runs"]) == 2
    png = tmp_path / "r.png"
    assert main(["plot", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_experiment_on_the_armar3_arm(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    out = tmp_path / "a.json"
    assert main(["experiment", "--env", "armar3", "--goal", "0.62,-0.3,1.4", *TINY,
                 "--trace", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["config"]["env"] == "armar3"
    assert data["config"]["armar3"]["target"] == [0.62, -0.3, 1.4]
    summary = data["summary"]
    # 7.8974968741 steps (step 400): nearest_touching_posture_joints over search seeds 12345
    # and 0-7 spans 5.6e-11, the BLAS kernel moves the 12th digit; 1e-6 is far above both.
    assert summary["optimal_steps"] == pytest.approx(7.8974969, abs=1e-6)
    assert len(data["runs"]) == 2
    assert main(["task", "--env", "armar3"]) == 0
    assert "optimal_steps" in capsys.readouterr().out
    png = tmp_path / "paths.png"
    assert main(["plot", str(out), "--hand-paths", "1,5", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(out), "--hand-paths", "9", "--out", str(png)]) == 2
    assert "not traced" in capsys.readouterr().err


def test_sweep_grid_and_its_plot(tmp_path: Path) -> None:
    assert main(["sweep", "--name", "g", "--grid", "learning.discount=0,0.3", *TINY,
                 "--out-dir", str(tmp_path)]) == 0
    index = json.loads((tmp_path / "g.json").read_text())
    assert [c["label"] for c in index["conditions"]] == ["discount=0", "discount=0.3"]
    assert main(["plot", str(tmp_path / "g.json"), "--out", str(tmp_path / "g.png")]) == 0


@pytest.mark.parametrize(("argv", "needle"), [
    (["--set", "action.step_length=-5"], "action.step_length"),
    (["--reward", "Z"], "reward.structure"),
    (["--set", "kernels.count=0"], "kernels.count"),
    (["--start", "nan,10,10,10"], "paper_arm.start_deg[0]"),
    (["--set", "learning.nope=1"], "learning.nope"),
    (["--goal", "1,2"], "--goal"),
    (["--env", "armar3", "--goal", "0,nan,1"], "armar3.target"),
    (["--env", "armar3", "--goal", "3,3,3", *TINY], "within reach"),
    (["--env", "armar3", "--start", "170,75,90,0"], "armar3.start_deg"),
])
def test_bad_input_is_a_clear_error(argv: list[str], needle: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["experiment", *argv, "--quiet"]) == 2
    assert needle in capsys.readouterr().err


def test_plot_rejects_a_foreign_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "x.json"
    bad.write_text("{}")
    assert main(["plot", str(bad)]) == 2
    assert "not a reach-rl result file" in capsys.readouterr().err


def test_config_yaml_mirrors_the_defaults_one_to_one() -> None:
    committed = (ROOT / "config" / "experiment.yaml").read_text()
    assert committed == defaults_yaml(), "regenerate: python -m reach_rl_ros.cli defaults"
    data = yaml.safe_load(committed)
    assert ExperimentConfig.from_dict(data) == ExperimentConfig()


def test_config_file_option(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("reward:\n  structure: A\nkernels:\n  count: 1500\n")
    out = tmp_path / "r.json"
    assert main(["experiment", "--config", str(cfg), "--repeats", "1", "--train-trials", "1",
                 "--test-trials", "1", "--quiet", "--jobs", "1", "--set",
                 "path_limit.initial=50", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["config"]["reward"]["structure"] == "A"


def test_sweep_resume_reuses_identical_conditions(tmp_path: Path) -> None:
    argv = ["sweep", "--name", "r", "--vary", "learning.discount=0.3", *TINY,
            "--out-dir", str(tmp_path)]
    assert main(argv) == 0
    files = sorted((tmp_path / "r").glob("*.json"))
    assert [f.name for f in files] == ["default.json", "discount=0.3.json"]
    stamps = [f.stat().st_mtime_ns for f in files]
    assert main([*argv, "--resume"]) == 0
    assert [f.stat().st_mtime_ns for f in files] == stamps


def test_coach_experiment_and_its_figures(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "c.json"
    assert main(["coach-experiment", "--repeats", "2", "--jobs", "1", "--quiet",
                 "--variant", "directional", "--variant", "none",
                 "--set", "coaching.teacher_trials=3", "--set", "coaching.coached_trials=2",
                 "--set", "coaching.free_trials=3", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["variants"] == ["directional", "none"]
    summary = data["summary"]
    for v in ("directional", "none"):
        assert {"convergence_trial_median", "converged_within_2",
                "success_rate_after_release"} <= set(summary[v])
    assert len(data["runs"]) == 2
    png = tmp_path / "c.png"
    assert main(["plot", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["coach-experiment", "--set", "coaching.nope=1", "--quiet"]) == 2
    assert "coaching.nope" in capsys.readouterr().err


def test_coach_experiment_release_reward(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "c.json"
    tiny = ["coach-experiment", "--repeats", "1", "--jobs", "1", "--quiet", "--variant", "none",
            "--set", "coaching.teacher_trials=2", "--set", "coaching.coached_trials=1",
            "--set", "coaching.free_trials=2", "--out", str(out)]
    assert main([*tiny, "--release-reward", "A"]) == 0
    assert "reward: teacher D, learner A" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["coaching"]["release_reward"] == "A"
    assert data["config"]["reward"]["structure"] == "D"  # the teacher's
    assert main([*tiny, "--set", "coaching.release_reward=E"]) == 0
    assert json.loads(out.read_text())["coaching"]["release_reward"] == "E"
    assert main([*tiny, "--set", "coaching.release_reward=Q"]) == 2
    assert "coaching.release_reward must be one of" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*tiny, "--release-reward", "Q"])


@pytest.mark.slow
def test_coach_figures(tmp_path: Path) -> None:
    assert main(["coach-figures", "--out", str(tmp_path)]) == 0
    for name in ("coach_fig3_teacher.png", "coach_fig4.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_archetypes_counts_the_repeats_of_result_files(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    out = tmp_path / "r.json"
    assert main(["experiment", *TINY, "--out", str(out)]) == 0
    capsys.readouterr()
    png = tmp_path / "a.png"
    assert main(["archetypes", str(out), str(out), "--label", "mine", "--plot", str(png)]) == 0
    table = capsys.readouterr().out
    rows = [line for line in table.splitlines() if line.startswith("| mine")
            or line.startswith(f"| {tmp_path.name}/r ")]
    assert len(rows) == 2
    counts = [int(v) for v in rows[0].strip("|").split("|")[1:]]
    assert counts[0] == 2 and sum(counts[1:]) == 2  # 2 repeats, each with one label
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["archetypes", str(out), "--label", "a", "--label", "b"]) == 2

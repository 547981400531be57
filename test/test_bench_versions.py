"""bench/bench_versions.py still runs (this tree against its own HEAD, a tiny experiment) and
writes its JSON; its comparison helpers call differences right. No timing is asserted."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "bench_versions.py"
TINY = ["--baseline", "HEAD", "--rounds", "1", "--repeats", "2", "--engine", "numpy",
        "--quiet"]


def load_bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("bench_versions", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_bench(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_this_tree_against_its_head(tmp_path: Path) -> None:
    out = tmp_path / "versions.json"
    done = run_bench([*TINY, "--skip-ros", "--out", str(out)], timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "experiment summaries identical: yes" in done.stdout
    data = json.loads(out.read_text())
    assert data["schema"] == "reach_rl_ros.bench_versions/1"
    base, cand = data["versions"]["baseline"], data["versions"]["candidate"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    assert base["source"] == "rev" and base["commit"] == head and base["temporary"] is True
    assert cand["source"] == "directory" and Path(cand["tree"]) == ROOT
    # Each version imported its own tree, and the baseline's copy is gone afterwards.
    assert Path(base["imports"]).is_relative_to(base["tree"])
    assert Path(cand["imports"]).is_relative_to(ROOT)
    assert not Path(base["tree"]).exists()
    exp = data["experiment"]
    assert exp["summaries_identical"] is True and exp["runs_identical"] is True
    assert exp["compared_runs"] == 4  # one warm-up and one round of each version
    assert exp["engines"] == {"baseline": ["numpy"], "candidate": ["numpy"]}
    assert exp["summary"]["repeats"] == 2
    assert "--repeats" in exp["command"] and exp["command"][-1] == "<tmp>.json"
    wall = exp["wall_seconds"]
    for name in ("baseline", "candidate"):
        assert len(wall[name]["values"]) == 1 and wall[name]["median"] > 0
        assert len(data["experiment"]["warmup_seconds"][name]) == 1
    assert wall["ratio_candidate_over_baseline"] == pytest.approx(
        wall["candidate"]["median"] / wall["baseline"]["median"])
    assert wall["verdict"].startswith("too few rounds")
    assert data["ros_loop"] is None


def test_unknown_baseline_fails_clearly(tmp_path: Path) -> None:
    out = tmp_path / "versions.json"
    done = run_bench(["--baseline", "no-such-rev-xyz", "--skip-ros", "--out", str(out)],
                     timeout=60)
    assert done.returncode == 2
    assert "no-such-rev-xyz" in done.stderr
    assert not out.exists()


def test_candidate_must_be_a_package_tree(tmp_path: Path) -> None:
    done = run_bench(["--baseline", "HEAD", "--candidate", str(tmp_path), "--skip-ros",
                      "--out", str(tmp_path / "v.json")], timeout=60)
    assert done.returncode == 2
    assert "not a reach_rl_ros tree" in done.stderr


def test_bad_options_are_refused() -> None:
    bench = load_bench()
    with pytest.raises(SystemExit):
        bench.main(["--baseline", "HEAD", "--rounds", "0"])
    with pytest.raises(SystemExit):  # not a ROS domain id on Linux
        bench.main(["--baseline", "HEAD", "--domain-base", "150"])
    assert bench.domain_range(230) == range(230, 233)
    assert bench.domain_range(99) == range(99, 102)


def test_compare_calls_differences_only_when_every_round_agrees() -> None:
    bench = load_bench()
    faster = bench.compare([2.0, 2.2, 2.1], [1.0, 1.1, 1.2], higher_is_better=False)
    assert faster["verdict"] == "candidate faster"
    assert faster["ratio_candidate_over_baseline"] == pytest.approx(1.1 / 2.1)
    assert faster["paired_ratios"] == pytest.approx([0.5, 0.5, 1.2 / 2.1])
    assert faster["baseline"]["spread"] == pytest.approx(0.2 / 2.1)
    slower = bench.compare([300.0, 310.0, 305.0], [200.0, 210.0, 190.0], higher_is_better=True)
    assert slower["verdict"] == "candidate slower"
    mixed = bench.compare([1.0, 1.0, 1.0], [0.9, 1.1, 1.0], higher_is_better=False)
    assert mixed["verdict"] == "within noise"
    assert bench.compare([1.0], [0.5], higher_is_better=False)["verdict"].startswith("too few")


def test_identical_means_equal_everywhere() -> None:
    bench = load_bench()
    same = {"test_mean_steps": 11.459147972833916, "repeats": 50}
    assert bench.all_identical([same, dict(same), dict(same)])
    assert not bench.all_identical([same, dict(same), {**same, "test_mean_steps": 11.4591}])


def test_subprocess_environment_points_at_one_tree(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    bench = load_bench()
    other = tmp_path / "other"
    (other / "reach_rl_ros").mkdir(parents=True)
    monkeypatch.setenv("PYTHONPATH", f"{other}:/opt/some/lib")
    env = bench.version_env(tmp_path / "tree", domain=77)
    assert env["PYTHONPATH"].split(":") == [str(tmp_path / "tree"), "/opt/some/lib"]
    assert env["ROS_DOMAIN_ID"] == "77"


@pytest.mark.ros
@pytest.mark.slow
def test_ros_loop_side_by_side(tmp_path: Path) -> None:
    out = tmp_path / "versions.json"
    # seed 6: a 31-step first trial with the learner node's defaults (seed 3's, once 40 steps,
    # is 788 since: over four minutes at the URDF's pace, near the timeout)
    done = run_bench([*TINY, "--warmups", "0", "--ros-trials", "1", "--ros-seed", "6",
                      "--domain-base", "86", "--out", str(out)], timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    ros = json.loads(out.read_text())["ros_loop"]
    assert ros["trials"] == 1 and len(ros["domains"]) == 2
    assert set(ros["domains"] + ros["busy_domains_skipped"]) <= set(range(86, 102))
    assert set(ros["ways"]) == {"dds_separate_processes", "dds_one_process", "in_process"}
    for row in ros["ways"].values():
        for name in ("baseline", "candidate"):
            assert row[name]["median"] > 0 and row["commands"][name][0] > 0

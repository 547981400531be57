"""bench/peers without Stable-Baselines3 or torch: its metrics on made-up episode logs, the
episode recorder on a registered env, the summary and the figure from made-up runs, the kernel
learner's run, and the command's message when SB3 is missing."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import reach_rl_ros  # noqa: F401  (registers the env ids)
from bench.peers import run_her, run_peers
from bench.peers.metrics import (
    EpisodeLog,
    env_steps_to_episode,
    episodes_to_success,
    final_path_ratio,
    median_or_none,
    padded,
    rolling_success,
)
from bench.peers.plot import curve_bands, plot_learning_curves
from bench.peers.recording import EpisodeRecorder
from reach_rl_ros.config import ExperimentConfig, GeneralizeConfig
from reach_rl_ros.experiments.generalize import held_out_targets, summarise
from reach_rl_ros.experiments.protocol import make_env

ROOT = Path(__file__).resolve().parents[1]
PAPER_ARM = "reach_rl_ros/PaperArm-v0"


# -- metrics ---------------------------------------------------------------------------------

def test_episodes_to_success_is_the_end_of_the_first_window_at_90_percent() -> None:
    reached = [False] * 5 + [True] * 10
    # the window of episodes 5–14 holds one failure (episode 5): 9 of 10, the first at 90 %
    assert episodes_to_success(reached) == 14
    assert episodes_to_success(reached, threshold=1.0) == 15
    assert episodes_to_success([True] * 10) == 10


def test_episodes_to_success_never_when_no_window_gets_there() -> None:
    assert episodes_to_success([True, False] * 40) is None
    assert episodes_to_success([True] * 9) is None  # fewer episodes than one window
    assert episodes_to_success([]) is None
    # 8 of 10 in every window: just short of 90 %
    assert episodes_to_success(([True] * 4 + [False]) * 10) is None


def test_rolling_success_averages_over_the_episodes_so_far_then_the_window() -> None:
    curve = rolling_success([True, False, True, True], window=2)
    assert curve.tolist() == [1.0, 0.5, 0.5, 1.0]
    assert rolling_success([False] * 3 + [True] * 10)[-1] == 1.0
    assert rolling_success([False] * 3 + [True] * 10)[9] == pytest.approx(0.7)
    with pytest.raises(ValueError):
        rolling_success([True], window=0)


def test_env_steps_to_episode_sums_the_lengths_up_to_it() -> None:
    assert env_steps_to_episode([5, 3, 2], 2) == 8
    assert env_steps_to_episode([5, 3, 2], 3) == 10
    assert env_steps_to_episode([5, 3, 2], None) is None
    with pytest.raises(ValueError):
        env_steps_to_episode([5, 3, 2], 4)


def test_final_path_ratio_counts_only_the_successful_last_episodes() -> None:
    log = EpisodeLog()
    for steps, reached in [(200, False)] * 5 + [(14, True), (200, False), (10, True)]:
        log.add(steps, reached)
    assert final_path_ratio(log, optimal_steps=6.0, last=3) == pytest.approx(12.0 / 6.0)
    assert final_path_ratio(log, optimal_steps=6.0, last=2) == pytest.approx(10.0 / 6.0)
    failed = EpisodeLog([200, 200], [False, False])
    assert final_path_ratio(failed, optimal_steps=6.0) is None
    with pytest.raises(ValueError):
        final_path_ratio(log, optimal_steps=0.0)


def test_episode_log_rejects_an_empty_episode_and_counts_steps() -> None:
    log = EpisodeLog()
    log.add(3, True)
    log.add(4, False)
    assert len(log) == 2 and log.env_steps == 7
    with pytest.raises(ValueError):
        log.add(0, True)


def test_median_and_padding_leave_out_what_is_missing() -> None:
    assert median_or_none([None, 3, 1, None, 2]) == 2.0
    assert median_or_none([None, float("nan")]) is None
    table = padded([[1, 2, 3], [4]])
    assert table.shape == (2, 3) and table[0].tolist() == [1, 2, 3]
    assert table[1, 0] == 4 and np.isnan(table[1, 1:]).all()
    median, low, high = curve_bands([[1.0, 1.0], [3.0]])
    assert median.tolist() == [2.0, 1.0] and low[0] == 1.5 and high[0] == 2.5


# -- the recorder on a registered env --------------------------------------------------------

def test_episode_recorder_logs_every_finished_episode_as_the_env_ended_it() -> None:
    env = EpisodeRecorder(gymnasium.make(PAPER_ARM, reward="dense", max_episode_steps=30))
    env.action_space.seed(0)
    env.reset(seed=0)
    taken, ended, touched = 0, 0, []
    while ended < 6:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        taken += 1
        if terminated or truncated:
            ended += 1
            touched.append(bool(info["is_success"]))
            assert terminated == info["is_success"]  # only a touch terminates
            env.reset()
    assert len(env.log) == 6 and env.log.env_steps == taken
    assert env.log.reached == touched
    assert all(steps == 30 for steps, ok in zip(env.log.steps, env.log.reached) if not ok)


# -- the bench's bookkeeping -----------------------------------------------------------------

def made_up_run(learner: str, reward: str, seed: int, reached: list[bool],
                steps: list[int]) -> dict:
    log = EpisodeLog(list(steps), list(reached))
    episode = episodes_to_success(reached)
    return {"learner": learner, "reward": reward, "seed": seed, "settings": {},
            "episodes": len(log), "env_steps": log.env_steps, "seconds": 1.0 + seed,
            "episodes_to_90": episode, "env_steps_to_90": env_steps_to_episode(steps, episode),
            "final_path_ratio": final_path_ratio(log, 5.0), "final_success": 1.0,
            "eval_success": 0.5, "eval_path_ratio": None, "steps": steps, "reached": reached}


def made_up_result() -> dict:
    good = [False] * 3 + [True] * 17
    runs = [made_up_run("kernel", "paper", s, good, [40, 30, 20] + [10] * 17) for s in range(3)]
    runs += [made_up_run("sac", "dense", s, [False, True] * 10, [200, 8] * 10) for s in range(3)]
    return {"env": PAPER_ARM, "optimal_steps": 5.0, "runs": runs,
            "budget": {"episodes": 20, "env_steps": 5000, "time_limit": 200}}


def test_summary_rows_count_the_seeds_at_90_percent_and_say_never() -> None:
    rows = run_peers.summary_rows(made_up_result()["runs"])
    kernel, sac = rows
    assert (kernel["learner"], kernel["seeds"], kernel["seeds_reaching_90"]) == ("kernel", 3, 3)
    assert kernel["episodes_to_90_median"] == 12 and kernel["final_path_ratio_median"] == 2.0
    assert kernel["env_steps_to_90_median"] == 40 + 30 + 20 + 9 * 10
    assert sac["seeds_reaching_90"] == 0 and sac["episodes_to_90_median"] is None
    table = run_peers.markdown_table(rows)
    assert "| kernel | D + punishment (paper) | 3 of 3 | 12 (12–12) |" in table
    assert "| SAC | dense | 0 of 3 | never |" in table


def test_conditions_give_the_kernel_learner_only_the_paper_reward() -> None:
    pairs = run_peers.conditions(["kernel", "sac", "ppo"], ["paper", "dense"])
    assert pairs == [("kernel", "paper"), ("sac", "paper"), ("sac", "dense"),
                     ("ppo", "paper"), ("ppo", "dense")]
    assert run_peers.conditions(["kernel", "sac"], ["dense"]) == [("kernel", "paper"),
                                                                  ("sac", "dense")]


def test_settings_parse_over_the_defaults_and_reject_nonsense() -> None:
    settings = run_peers.parse_settings(["sac.gamma=0.9", "ppo.n_steps=512",
                                         "sac.train_freq=(1, 'episode')"])
    assert settings["sac"]["gamma"] == 0.9 and settings["ppo"]["n_steps"] == 512
    assert settings["sac"]["train_freq"] == (1, "episode")
    assert settings["td3"] == run_peers.DEEP_SETTINGS["td3"]
    assert "gamma" not in run_peers.DEEP_SETTINGS["sac"]  # the defaults were not changed
    for bad in ("gamma=0.9", "dqn.gamma=0.9", "sac.=1", "sac.gamma"):
        with pytest.raises(SystemExit):
            run_peers.parse_settings([bad])


def test_the_figure_is_drawn_from_made_up_runs(tmp_path: Path) -> None:
    figure = tmp_path / "curves.png"
    plot_learning_curves(made_up_result(), figure)
    assert figure.stat().st_size > 10_000


def test_a_kernel_run_stops_at_its_budget_and_is_scored() -> None:
    budget = run_peers.Budget(episodes=6, env_steps=100_000, eval_episodes=2)
    spec = run_peers.RunSpec("kernel", "paper", 0, PAPER_ARM, budget)
    run = run_peers.run_one(spec, optimal=6.7)
    assert run["episodes"] == 6 and len(run["steps"]) == 6
    assert run["env_steps"] == sum(run["steps"]) and run["seconds"] > 0
    assert run["episodes_to_90"] is None  # fewer episodes than one window
    short = run_peers.run_one(
        run_peers.RunSpec("kernel", "paper", 0, PAPER_ARM,
                          run_peers.Budget(episodes=6, env_steps=1, eval_episodes=1)), 6.7)
    assert short["episodes"] == 1  # the step budget ends the run after its first episode
    with pytest.raises(ValueError):
        run_peers.kernel_run(run_peers.RunSpec("kernel", "dense", 0, PAPER_ARM, budget))


def test_the_bench_reports_after_every_run_so_that_a_cut_short_bench_keeps_its_runs() -> None:
    budget = run_peers.Budget(episodes=3, eval_episodes=1)
    specs = [run_peers.RunSpec("kernel", "paper", seed, PAPER_ARM, budget) for seed in (0, 1)]
    seen: list[int] = []
    runs = run_peers.run_bench(specs, 6.7, jobs=1, finished=lambda so_far: seen.append(
        len(so_far)))
    assert seen == [1, 2] and [r["seed"] for r in runs] == [0, 1]


# -- without SB3 -----------------------------------------------------------------------------

def test_the_command_says_what_to_install_when_sb3_is_missing(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ImportError
    out = tmp_path / "peers.json"
    with pytest.raises(SystemExit) as stopped:
        run_peers.main(["--quick", "--out", str(out)])
    message = str(stopped.value)
    assert "stable_baselines3" in message and "[peers]" in message and "venv" in message
    assert not out.exists()


def test_importing_bench_peers_loads_neither_torch_nor_sb3() -> None:
    code = ("import sys, bench.peers.run_peers, bench.peers.plot; "
            "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env={"PYTHONPATH": str(ROOT),
                                                       "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_table_is_printed_from_a_results_json_without_sb3(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
        ) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    path = tmp_path / "peers.json"
    path.write_text(json.dumps(made_up_result()), encoding="utf-8")
    run_peers.main(["--table", str(path)])
    assert "| SAC | dense | 0 of 3 | never |" in capsys.readouterr().out


@pytest.mark.parametrize("path", sorted((ROOT / "bench" / "peers").glob("*.json")),
                         ids=lambda p: p.name)
def test_the_committed_results_are_what_their_runs_give(path: Path) -> None:
    """Every summary row and score in a results JSON is what its runs give (nothing edited)."""
    result = json.loads(path.read_text(encoding="utf-8"))
    assert result["summary"] == run_peers.summary_rows(result["runs"])
    for run in result["runs"]:
        assert run["episodes_to_90"] == episodes_to_success(run["reached"])
        assert run["env_steps"] == sum(run["steps"]) and run["episodes"] == len(run["steps"])
        log = EpisodeLog(run["steps"], run["reached"])
        assert run["final_path_ratio"] == final_path_ratio(log, result["optimal_steps"])


# -- run_her: SAC + HER against generalize's held-out targets (the parts without SB3) --------

class FixedPolicy:
    """A stand-in for an SB3 model: always the same action."""

    def __init__(self, action: np.ndarray) -> None:
        self.action = action

    def predict(self, obs: dict, deterministic: bool = False) -> tuple[np.ndarray, None]:
        assert deterministic and set(obs) == {"observation", "achieved_goal", "desired_goal"}
        return self.action, None


def test_her_env_sees_the_posture_in_minus_one_to_one_and_the_goals_in_metres() -> None:
    env = run_her.goal_env("paper-arm", time_limit=7)
    obs, _ = env.reset(seed=0)
    inner = env.unwrapped
    assert env.observation_space["observation"].contains(obs["observation"])
    np.testing.assert_allclose(obs["observation"],
                               2 * inner.task.start / (inner.high - inner.low) - 1)
    np.testing.assert_array_equal(obs["desired_goal"], inner.target)
    steps = 0
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(np.zeros(4))
        steps += 1
        done = terminated or truncated
    assert steps == 7 and truncated  # the time limit given, not the registered 1000


def test_her_held_out_targets_are_generalizes_and_a_foreign_json_is_refused() -> None:
    env = make_env(ExperimentConfig(env="paper-arm"))
    expected = held_out_targets(env, GeneralizeConfig(test_targets=3), 5)
    known = {5: {"test": [{"target": t.tolist(), "optimal_steps": 2.0 + i}
                          for i, t in enumerate(expected)]}}
    targets, optimal = run_her.held_out("paper-arm", 5, 3, known)
    np.testing.assert_array_equal(targets, expected)
    assert optimal == [2.0, 3.0, 4.0]  # read, not computed
    known[5]["test"][1]["target"][0] += 1e-9
    with pytest.raises(SystemExit):
        run_her.held_out("paper-arm", 5, 3, known)


def test_her_first_trials_are_one_episode_per_target_cut_at_the_path_limit() -> None:
    targets = np.array([[0.3, 1.2, 0.9], [-1.0, 0.5, 0.2]])
    rows = run_her.first_trials(FixedPolicy(np.zeros(4)), "paper-arm", 0, targets, [4.0, 8.0],
                                path_limit=5)
    assert [row["target"] for row in rows] == targets.tolist()
    for row, best in zip(rows, (4.0, 8.0)):
        first = row[run_her.LEARNER]
        assert first["steps"] == [first["first_steps"]] and first["first_steps"] <= 5
        assert first["first_over_optimal"] == first["first_steps"] / best
        assert first["first_reached"] == (first["first_steps"] < 5)
    summary = summarise([{"test": rows}], run_her.LEARNER)
    assert summary["held_out_targets"] == 2


def her_result() -> dict:
    rows = [{"target": [0.0, 0.0, 1.0], "optimal_steps": 4.0,
             run_her.LEARNER: {"first_reached": reached, "first_steps": steps,
                               "first_over_optimal": steps / 4.0, "reached": [reached],
                               "steps": [steps]}}
            for reached, steps in ((True, 6), (False, 1000))]
    runs = [{"seed": 0, "train_episodes": 80, "train_steps": 17803, "train_success": 0.1,
             "train_seconds": 500.0, "eval_seconds": 10.0, "test": rows}]
    return {"label": "made up", "budget": asdict(run_her.HerBudget()), "test_targets": 2,
            "summary": summarise(runs, run_her.LEARNER), "runs": runs}


def test_her_table_sets_sac_beside_our_rows_on_the_same_seeds(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
        ) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    ours_row = {"first_reached": True, "first_over_optimal": 2.0, "reached": [True],
                "steps": [8]}
    generalize = {"runs": [{"seed": s, "train_trials": 400, "train_steps": 17000 + s,
                            "test": [{"field": ours_row, "per_target": ours_row}] * 3}
                           for s in (0, 1)]}
    her, gen = tmp_path / "her.json", tmp_path / "gen.json"
    her.write_text(json.dumps(her_result()), encoding="utf-8")
    gen.write_text(json.dumps(generalize), encoding="utf-8")
    run_her.main(["--table", str(her), "--generalize", str(gen)])
    out = capsys.readouterr().out
    assert "| ours: field over (posture, target) | 400 trials, 17000 steps | 100.0 % |" in out
    assert "| 2 (1 seeds) |" in out  # seed 0 only, its first 2 targets: as SAC's run
    assert ("| SAC + HER (made up) | 80 episodes, 17803 steps (cap 400 / 30000) | 50.0 % | "
            "1.50 / 1.50 | 50.0 % |") in out  # within 1.5 × of all targets


def test_her_command_says_what_to_install_when_sb3_is_missing(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    out = tmp_path / "her.json"
    with pytest.raises(SystemExit) as stopped:
        run_her.main(["--env", "paper-arm", "--seeds", "1", "--out", str(out)])
    assert "stable_baselines3" in str(stopped.value) and not out.exists()


@pytest.mark.parametrize("path", sorted((ROOT / "bench" / "peers" / "her").glob("[!g]*.json")),
                         ids=lambda p: p.name)
def test_the_committed_her_results_are_what_their_runs_give(path: Path) -> None:
    """A SAC + HER JSON's summary and ratios are what its rows give (nothing edited)."""
    result = json.loads(path.read_text(encoding="utf-8"))
    assert result["summary"] == summarise(result["runs"], run_her.LEARNER)
    for run in result["runs"]:
        assert len(run["test"]) == result["test_targets"]
        for row in run["test"]:
            first = row[run_her.LEARNER]
            assert first["first_over_optimal"] == first["first_steps"] / row["optimal_steps"]
            assert first["first_reached"] or first["first_steps"] == 1000

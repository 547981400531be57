"""Weights files: every bad file is refused whole and changes nothing, names stay inside the
weights folder, saves survive SIGKILL, and targets beyond max_targets are evicted to files
and come back."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import random
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from reach_rl_ros.config.components import ExperimentConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.target_memory import EVICTED_FOLDER
from reach_rl_ros.learners.weights import read_weights, weights_dir_for, weights_path
from reach_rl_ros.node_logic.learner_loop import LearnerLoop

ROOT = Path(__file__).resolve().parents[1]
CFG = ExperimentConfig(env="paper-arm").with_overrides(
    {"kernels.count": 300, "path_limit.initial": 300, "path_limit.undo_failed": False})


def _agent(seed: object = (3, 1), **kwargs: object) -> ReachingAgent:
    return ReachingAgent(seed, 4, CFG.kernels, CFG.action, CFG.learning, CFG.reward,
                         CFG.path_limit, **kwargs)


def _learned_agent() -> ReachingAgent:
    """Two targets learned, a third one with a trial under way."""
    env = make_env(CFG)
    agent = _agent()
    run_trials(agent, env, 2)
    agent.switch_target("b")
    run_trials(agent, env, 1)
    agent.begin_trial(env.start, float(env.distance(env.start[None])[0]))
    for _ in range(3):
        posture = agent.propose()
        agent.observe(posture, float(env.distance(posture[None])[0]), False)
    assert agent.in_trial and agent.steps == 3
    return agent


def _state(agent: ReachingAgent) -> tuple:
    return (agent.weights().tobytes(), agent.q.committed_weights(0).tobytes(), agent.targets,
            agent.target, agent.trial, agent.path_limit, agent.in_trial, agent.steps,
            sorted(agent._memory.keys()))


# -- a good file and its parts ------------------------------------------------------------------
def _members(path: Path) -> dict[str, object]:
    with np.load(path, allow_pickle=False) as data:
        return {"meta": json.loads(str(data["meta"])), "centers": data["centers"].copy(),
                "radii": data["radii"].copy(), "weights": data["weights"].copy()}


def _write(path: Path, parts: dict[str, object]) -> None:
    """A zip of .npy members as a tool other than ours could write it (pickles included)."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, value in parts.items():
            if isinstance(value, bytes):
                archive.writestr(f"{name}.npy", value)
                continue
            if isinstance(value, dict):
                value = np.array(json.dumps(value))
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.asanyarray(value), allow_pickle=True)
            archive.writestr(f"{name}.npy", buffer.getvalue())


def _change(**meta: object) -> Callable[[dict], None]:
    def apply(parts: dict) -> None:
        for key, value in meta.items():
            if value is KeyError:
                del parts["meta"][key]
            else:
                parts["meta"][key] = value(parts["meta"]) if callable(value) else value
    return apply


def _set(name: str, make: Callable[[dict], object]) -> Callable[[dict], None]:
    def apply(parts: dict) -> None:
        if make is KeyError:
            del parts[name]
        else:
            parts[name] = make(parts)
    return apply


def _kernels(**changes: object) -> Callable[[dict], None]:
    def apply(parts: dict) -> None:
        for key, value in changes.items():
            if value is KeyError:
                del parts["meta"]["kernels"][key]
            else:
                parts["meta"]["kernels"][key] = value
    return apply


def _nan(parts: dict) -> np.ndarray:
    w = parts["weights"].copy()
    w[0, 3, 1, 0] = np.nan
    return w


def _inf(parts: dict) -> np.ndarray:
    w = parts["weights"].copy()
    w[-1, 0, 0, 1] = -np.inf
    return w


# name → (corruption of the parts, or raw bytes from the good file's bytes; the reason expected)
BAD_PARTS: dict[str, tuple[Callable[[dict], None], str]] = {
    "zip without meta": (_set("meta", KeyError), "holds"),
    "extra member": (_set("extra", lambda p: np.zeros(2)), "holds"),
    "meta not JSON": (_set("meta", lambda p: np.array("{targets: [")), "meta: not JSON"),
    "meta a list": (_set("meta", lambda p: np.array("[1, 2]")), "expected a JSON object"),
    "meta an object array": (_set("meta", lambda p: np.array({"a": 1}, dtype=object)),
                             "meta: expected one text"),
    "meta as bytes": (_set("meta", lambda p: np.array(b"{}")), "meta: expected one text"),
    "wrong schema": (_change(schema="reach_rl_ros.weights/0"), "meta.schema"),
    "no schema": (_change(schema=KeyError), "meta.schema"),
    "missing field": (_change(trials=KeyError), "missing field(s) trials"),
    "extra field": (_change(owner="someone"), "unknown field(s) owner"),
    "missing kernel field": (_kernels(sigma=KeyError), "meta.kernels: missing ['sigma']"),
    "extra kernel field": (_kernels(colour="red"), "meta.kernels"),
    "kernel count a float": (_kernels(count=300.0), "meta.kernels.count"),
    "bad kernel value": (_kernels(index="octree"), "meta.kernels"),
    "dims a string": (_change(dims="4"), "meta.dims"),
    "targets not a list": (_change(targets="default"), "meta.targets"),
    "a target not a name": (_change(targets=lambda m: [m["targets"][0], 7]), "meta.targets[1]"),
    "repeated targets": (_change(targets=lambda m: [m["targets"][0]] * 2), "names repeat"),
    "current target unknown": (_change(current_target="elsewhere"), "meta.current_target"),
    "short path_limits": (_change(path_limits=lambda m: m["path_limits"][:1]),
                          "meta.path_limits: expected a list of 2"),
    "short trials": (_change(trials=lambda m: m["trials"][:1]), "meta.trials: expected a list"),
    "path limit a string": (_change(path_limits=lambda m: ["x", 3]), "meta.path_limits[0]"),
    "path limit zero": (_change(path_limits=lambda m: [0, 3]), "meta.path_limits[0]"),
    "negative trials": (_change(trials=lambda m: [m["trials"][0], -1]), "meta.trials[1]"),
    "trials a bool": (_change(trials=lambda m: [True, 1]), "meta.trials[0]"),
    "trials a float": (_change(trials=lambda m: [1.0, 1]), "meta.trials[0]"),
    "int weights": (_set("weights", lambda p: p["weights"].astype(np.int64)),
                    "weights: expected float64"),
    "float32 weights": (_set("weights", lambda p: p["weights"].astype(np.float32)),
                        "weights: expected float64"),
    "object weights": (_set("weights", lambda p: p["weights"].astype(object)),
                       "weights: expected float64"),
    "NaN weights": (_set("weights", _nan), "weights: values are not all finite"),
    "inf weights": (_set("weights", _inf), "weights: values are not all finite"),
    "weights of one target fewer": (_set("weights", lambda p: p["weights"][:1]),
                                    "weights: shape"),
    "weights of fewer kernels": (_set("weights", lambda p: p["weights"][:, :-1]),
                                 "weights: shape"),
    "weights of another layout": (_set("weights", lambda p: p["weights"][..., None]),
                                  "weights: shape"),
    "centers of another shape": (_set("centers", lambda p: p["centers"][:, :3]),
                                 "centers: shape"),
    "NaN centers": (_set("centers", lambda p: p["centers"] * np.nan), "centers: values"),
    "zero radius": (_set("radii", lambda p: p["radii"] * 0.0), "radii: not all positive"),
    "a truncated member": (_set("weights", lambda p: _npy(p["weights"])[:-40]), "weights"),
    "other kernel layout": (_set("centers", lambda p: p["centers"] + 1.0),
                            "its kernel layout differs"),
    "other kernel configuration": (_kernels(sigma=100.0), "kernel configuration"),
    "more kernels (consistent)": (lambda p: _grow(p), "do not fit"),
}


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array)
    return buffer.getvalue()


def _grow(parts: dict) -> None:
    parts["meta"]["kernels"]["count"] = 301
    parts["centers"] = np.vstack([parts["centers"], parts["centers"][:1]])
    parts["radii"] = np.append(parts["radii"], 1.0)
    parts["weights"] = np.concatenate([parts["weights"], parts["weights"][:, :1]], axis=1)


BAD_BYTES: dict[str, tuple[Callable[[bytes], bytes], str]] = {
    "truncated": (lambda good: good[: len(good) // 2], "not a reach_rl_ros weights file"),
    "truncated at the end": (lambda good: good[:-10], "not a reach_rl_ros weights file"),
    "empty": (lambda good: b"", "it is empty"),
    "not a zip": (lambda good: b"\x93NUMPY not really" * 10, "not a reach_rl_ros weights file"),
    "a pickle": (lambda good: b"\x80\x04\x95" + b"\0" * 50, "not a reach_rl_ros weights file"),
    "a flipped byte": (lambda good: good[:200] + bytes([good[200] ^ 0xFF]) + good[201:],
                       "weights file"),
}


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("good") / "good.npz"
    agent = _learned_agent()
    agent.save(path)
    read_weights(path)  # it is good
    return path


@pytest.mark.parametrize("case", sorted(BAD_PARTS))
def test_a_bad_file_is_refused_with_its_reason_and_changes_nothing(
        case: str, good: Path, tmp_path: Path) -> None:
    corrupt, reason = BAD_PARTS[case]
    parts = _members(good)
    assert len(parts["meta"]["targets"]) == 2
    corrupt(parts)
    bad = tmp_path / "bad.npz"
    _write(bad, parts)
    agent = _learned_agent()
    before = _state(agent)
    with pytest.raises(ValueError) as refused:
        agent.load(bad)
    assert reason in str(refused.value) and str(bad) in str(refused.value), refused.value
    assert _state(agent) == before
    posture = agent.propose()  # the running trial goes on
    agent.observe(posture, 0.5, False)
    assert agent.steps == 4


@pytest.mark.parametrize("case", sorted(BAD_BYTES))
def test_a_damaged_file_is_refused_and_changes_nothing(case: str, good: Path,
                                                       tmp_path: Path) -> None:
    damage, reason = BAD_BYTES[case]
    bad = tmp_path / "bad.npz"
    bad.write_bytes(damage(good.read_bytes()))
    agent = _learned_agent()
    before = _state(agent)
    with pytest.raises(ValueError, match=r"bad\.npz") as refused:
        agent.load(bad)
    assert reason in str(refused.value), refused.value
    assert _state(agent) == before


def test_the_good_file_loads_after_all(good: Path) -> None:
    agent = _agent()
    agent.load(good)
    assert agent.targets == ["b", "default"] and agent.target == "b" and not agent.in_trial


# -- names and folders --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["", "a/b.npz", "../w.npz", "..", ".", "/etc/w.npz",
                                  "w\\x.npz", "w..npz", "x\0y"])
def test_weights_file_must_be_a_plain_name(name: str, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"learner\.weights_file"):
        LearnerNodeConfig(weights_file=name)
    with pytest.raises(ConfigError, match=r"coach\.weights_file"):
        CoachNodeConfig(weights_file=name)
    with pytest.raises(ValueError, match="weights file name"):
        weights_path(tmp_path, name)


def test_a_symlink_out_of_the_weights_folder_is_refused(good: Path, tmp_path: Path) -> None:
    folder = tmp_path / "weights"
    folder.mkdir()
    (folder / "out.npz").symlink_to(good)  # a good file, but elsewhere
    (folder / "ok.npz").write_bytes(good.read_bytes())
    (folder / "in.npz").symlink_to(folder / "ok.npz")
    with pytest.raises(ValueError, match="outside the weights folder"):
        weights_path(folder, "out.npz")
    assert weights_path(folder, "in.npz") == (folder / "ok.npz").resolve()
    config = LearnerNodeConfig(weights_dir=str(folder), weights_file="out.npz",
                               kernels=CFG.kernels)
    loop = LearnerLoop(config, lambda radians: None, lambda result: None)
    before = _state(loop.agent)
    with pytest.raises(ValueError, match="outside"):
        loop.load_weights(0.0)
    with pytest.raises(ValueError, match="outside"):
        loop.save_weights()
    assert _state(loop.agent) == before
    assert good.read_bytes() == (folder / "ok.npz").read_bytes()  # not written through


def test_the_default_weights_folder_is_per_node_under_the_ros_home(tmp_path: Path) -> None:
    env = {"ROS_HOME": str(tmp_path)}
    assert weights_dir_for("", "/learner", env) == tmp_path / "reach_rl_ros" / "learner"
    assert weights_dir_for("", "/robot1/learner", env) == (
        tmp_path / "reach_rl_ros" / "robot1" / "learner")
    assert weights_dir_for("", "/learner", {}) == Path.home() / ".ros/reach_rl_ros/learner"
    assert weights_dir_for("~/w", "/learner", env) == Path.home() / "w"
    assert weights_dir_for(str(tmp_path), "/x", env) == tmp_path


def test_save_creates_the_folder_and_an_empty_name_never_reaches_it(tmp_path: Path) -> None:
    folder = tmp_path / "a" / "b"
    config = LearnerNodeConfig(weights_dir=str(folder), kernels=CFG.kernels)
    loop = LearnerLoop(config, lambda radians: None, lambda result: None)
    path = loop.save_weights()
    assert path == folder.resolve() / "reach_rl_weights.npz" and path.is_file()
    assert not list(folder.glob("*.tmp"))
    with pytest.raises(ConfigError, match="weights_file must not be empty"):
        dataclasses.replace(config, weights_file="")
    with pytest.raises(ConfigError, match="max_targets"):
        dataclasses.replace(config, max_targets=0)


# -- a refused load leaves the running trial alone (LearnerLoop) --------------------------------
def test_a_refused_load_leaves_the_running_trial_as_it_was(good: Path, tmp_path: Path) -> None:
    parts = _members(good)
    parts["meta"]["path_limits"] = ["x", 3]  # once passed the checks and aborted the trial
    _write(tmp_path / "bad.npz", parts)
    commands: list[np.ndarray] = []
    config = LearnerNodeConfig(weights_dir=str(tmp_path), weights_file="bad.npz",
                               kernels=dataclasses.replace(CFG.kernels, count=2000))
    loop = LearnerLoop(config, commands.append, lambda result: None)
    start = np.radians(np.asarray(config.start_deg))
    loop.on_measurement(start, np.array([0.2, -0.3, 1.0]), 0.0)
    loop.set_target(np.array([0.5, -0.3, 1.1]), 0.0)
    loop.on_reached(commands[-1], 0.01)  # the start command's arrival echo
    loop.on_measurement(start, np.array([0.2, -0.3, 1.0]), 0.01)  # at the start: a trial
    assert loop.agent.in_trial and len(commands) == 2
    before = _state(loop.agent)
    with pytest.raises(ValueError, match=r"meta\.path_limits"):
        loop.load_weights(0.02)
    assert _state(loop.agent) == before and len(commands) == 2
    loop.on_measurement(commands[-1], np.array([0.21, -0.3, 1.0]), 0.03)  # there,
    loop.on_reached(commands[-1], 0.03)  # the arrival echo,
    loop.on_measurement(commands[-1], np.array([0.21, -0.3, 1.0]), 0.04)  # observed
    assert loop.agent.steps == 1 and len(commands) == 3


# -- saves survive SIGKILL ----------------------------------------------------------------------
SAVER = """
import sys, numpy as np
from reach_rl_ros.config.components import ExperimentConfig
from reach_rl_ros.learners.agent import ReachingAgent
from reach_rl_ros.learners.weights import read_weights
cfg = ExperimentConfig(env="paper-arm")
agent = ReachingAgent((3, 1), 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                      cfg.path_limit)
path = sys.argv[1]
try:
    agent.load(path)
    k = agent.trial
except ValueError:
    k = 0
rng = np.random.default_rng(k)
while True:
    k += 1
    agent.q.set_learner_weights(0, rng.normal(size=agent.weights().shape) + k)
    agent.q.commit(0)
    agent.trial = k
    agent.save(path)
    print(k, flush=True)
"""


def test_sigkill_during_saves_never_leaves_a_broken_file(tmp_path: Path) -> None:
    """A process saving (10,000 kernels, ≈ 0.6 MB) in a loop, killed at random moments: the
    file always loads and holds the last save that returned, or the one after it."""
    path = tmp_path / "w.npz"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    rng = random.Random(5)
    last = 0
    for _ in range(6):
        out = tmp_path / "out.txt"
        with out.open("w") as sink:
            proc = subprocess.Popen([sys.executable, "-c", SAVER, str(path)], stdout=sink,
                                    stderr=subprocess.STDOUT, env=env, cwd=tmp_path)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and len(out.read_text().split()) < 2:
            time.sleep(0.02)  # started and saving
        time.sleep(rng.uniform(0.0, 0.3))
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
        printed = [int(v) for v in out.read_text().split() if v.isdigit()]
        assert printed, out.read_text()
        data = read_weights(path)  # never broken
        trial = data.trials[0]
        assert printed[-1] <= trial <= printed[-1] + 1, (printed[-5:], trial)
        assert trial > last
        np.testing.assert_array_less(trial - 6.0, data.weights)  # its weights, whole
        last = trial


# -- bounded memory -----------------------------------------------------------------------------
def _remember(agent: ReachingAgent, i: int) -> None:
    agent.switch_target(f"t{i}")
    agent.q.set_learner_weights(0, np.full(agent.weights().shape, float(i)))
    agent.path_limit, agent.trial = 10 + i, 100 + i


def test_targets_beyond_max_targets_are_evicted_and_come_back(tmp_path: Path) -> None:
    agent = _agent(max_targets=3, weights_dir=tmp_path)
    for i in range(10):
        _remember(agent, i)
    assert agent.targets_in_memory == 3 and len(agent.targets) == 11  # "default" too
    files = sorted((tmp_path / EVICTED_FOLDER).iterdir())
    assert len(files) == 8 and all(f.suffix == ".npz" for f in files)
    agent.save(tmp_path / "all.npz")  # complete: evicted targets included
    data = read_weights(tmp_path / "all.npz")
    assert data.targets == agent.targets
    for i in range(10):
        j = data.targets.index(f"t{i}")
        assert (data.path_limits[j], data.weights[j].max()) == (10 + i, float(i))
    agent.switch_target("t0")  # evicted long ago: back with its weights, limit and trials
    assert agent.path_limit == 10 and np.all(agent.weights() == 0.0)
    assert agent._memory.counts("t1") == (11, 101)
    assert agent.targets_in_memory == 3
    other = _agent(max_targets=2, weights_dir=tmp_path / "other")
    other.load(tmp_path / "all.npz")
    assert other.targets_in_memory == 2 and other.targets == agent.targets
    other.switch_target("t4")
    assert other.path_limit == 14 and np.all(other.weights() == 4.0)
    agent.reset()
    assert agent.targets == ["t0"] and not (tmp_path / EVICTED_FOLDER).exists()


def test_an_eviction_that_cannot_be_written_keeps_the_target_in_memory(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the folder should be")
    warnings: list[str] = []
    agent = _agent(max_targets=2, weights_dir=blocker, warn=warnings.append)
    for i in range(4):
        _remember(agent, i)
    assert agent.targets_in_memory == 5 and warnings and "stays in memory" in warnings[-1]
    agent.switch_target("t1")
    assert agent.path_limit == 11

"""experiments.backends: Ray tasks on a local Ray instance give exactly the pool's runs, retry
a task whose worker died without changing its result, and report progress as today."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import ray

from reach_rl_ros.cli import main
from reach_rl_ros.config import BackendConfig, ConfigError, ExperimentConfig
from reach_rl_ros.experiments.backends import connect_ray, ray_cpus, run_calls
from reach_rl_ros.experiments.protocol import run_chunk, run_condition

SMALL = ExperimentConfig().with_overrides({
    "kernels.count": 1000, "protocol.repeats": 5, "protocol.train_trials": 4,
    "protocol.test_trials": 3, "protocol.seed": 11,
    "protocol.engine": "numpy"})  # Ray's fresh workers then skip loading the compiled loop
RAY = BackendConfig(kind="ray", jobs=3)


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """One local Ray instance of 2 CPUs for the module (starting one takes seconds)."""
    connect_ray(BackendConfig(kind="ray", jobs=2))  # ray.init(num_cpus=2, no dashboard)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # for die_once
    try:
        yield
    finally:
        ray.shutdown()


def test_ray_runs_are_the_pools_for_the_same_seed(local_ray: None) -> None:
    pool = run_condition(SMALL, jobs=2)
    seen: list[int] = []
    on_ray = run_condition(SMALL, progress=seen.append, backend=RAY)
    assert on_ray["runs"] == pool["runs"]
    assert json.dumps(on_ray["summary"]) == json.dumps(pool["summary"])
    assert sorted(seen) == [1, 2, 2] and on_ray["timing"]["backend"] == "ray"
    everything = run_condition(SMALL, backend=BackendConfig(kind="ray", jobs=0))
    assert everything["timing"]["jobs"] == ray_cpus(RAY) == 2
    assert everything["runs"] == pool["runs"]


def test_the_commands_take_backend_ray(local_ray: None, tmp_path: Path) -> None:
    tiny = ["--repeats", "3", "--train-trials", "2", "--test-trials", "2", "--seed", "4",
            "--quiet", "--set", "kernels.count=1500"]
    for backend in (["--jobs", "2"], ["--backend", "ray"]):
        name = backend[-1]
        assert main(["experiment", *tiny, *backend, "--out", str(tmp_path / f"{name}.json")]) == 0
        assert main(["coach-experiment", "--repeats", "2", "--quiet", *backend,
                     "--variant", "euclidean", "--set", "kernels.count=100",
                     "--set", "coaching.teacher_trials=3", "--set", "coaching.coached_trials=2",
                     "--set", "coaching.free_trials=2",
                     "--out", str(tmp_path / f"coach_{name}.json")]) == 0
        assert main(["sweep", "--name", "g", "--grid", "reward.structure=D,E", *tiny, *backend,
                     "--out-dir", str(tmp_path / f"sweep_{name}")]) == 0
    for pool_file, ray_file in (("2.json", "ray.json"), ("coach_2.json", "coach_ray.json"),
                                ("sweep_2/g/structure=E.json", "sweep_ray/g/structure=E.json")):
        pool, on_ray = (json.loads((tmp_path / f).read_text()) for f in (pool_file, ray_file))
        assert on_ray["runs"] == pool["runs"], ray_file
    assert main(["experiment", *tiny, "--address", "auto"]) == 2  # the pool has no address


def die_once(marker: str, *args: Any) -> dict[str, Any]:
    """run_chunk, but the first attempt kills its worker process (a lost worker)."""
    attempts = Path(marker)
    attempts.write_text(attempts.read_text() + "x" if attempts.exists() else "x")
    if attempts.read_text() == "x":
        os._exit(1)
    return run_chunk(*args)


def test_a_task_whose_worker_died_is_retried_with_the_same_result(local_ray: None,
                                                                   tmp_path: Path) -> None:
    calls = [(str(tmp_path / f"attempts{i}"), SMALL, [2 * i, 2 * i + 1]) for i in range(2)]
    results = run_calls(die_once, calls, RAY)
    for i, (_, config, repeats) in enumerate(calls):
        assert (tmp_path / f"attempts{i}").read_text() == "xx"  # killed once, run again
        expected = run_chunk(config, repeats)["records"]
        assert (results[i]["records"].steps == expected.steps).all()
        assert (results[i]["records"].reached == expected.reached).all()
    no_retry = BackendConfig(kind="ray", jobs=2, max_retries=0)
    with pytest.raises(ray.exceptions.RayError):
        run_calls(die_once, [(str(tmp_path / "once"), SMALL, [0])], no_retry)


def test_backend_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"backend\.kind"):
        BackendConfig(kind="dask")
    with pytest.raises(ConfigError, match=r"backend\.jobs"):
        BackendConfig(kind="pool", jobs=0)
    with pytest.raises(ConfigError, match="address"):
        BackendConfig(address="auto")
    with pytest.raises(ValueError, match="one weight per call"):
        run_calls(print, [(1,), (2,)], BackendConfig(), weights=[1])

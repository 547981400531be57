"""Where the repeats of an experiment run: a process pool on this machine, or Ray tasks.

Both take the same list of calls (a chunk of repeats each, or one coaching repeat) and return
the results in the order of the calls, so a run never depends on the backend: each repeat is
seeded on its own (``(seed, repeat)``), whichever process or machine runs it. Progress is
reported as calls finish.

Ray runs each call as a task (one CPU) with ``max_retries``: when a worker process or a node
dies, Ray runs the task again, from the same arguments and so the same seeds, and the result
is the one the lost worker would have returned. Only this module imports ray, and only when
the ray backend is asked for. Every machine of a cluster needs this package installed (the
tasks import it), as ``pip install -r requirements.txt`` and an install of the checkout give.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from reach_rl_ros.config import BackendConfig

LOCAL_START_ATTEMPTS = 3
"""Tries to start a local Ray instance: Ray gives its node 30 s to register, which a machine
busy with other work can miss (seen once on this 2-core machine at load average 12)."""
Progress = Callable[[int], None]
"""Told the weight (repeats) of each call that has finished."""


def run_calls(function: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
              backend: BackendConfig, progress: Progress | None = None,
              weights: Sequence[int] | None = None) -> list[Any]:
    """``function(*call)`` for every call, on the backend; results in the order of ``calls``.

    ``weights[i]`` is what call i counts for ``progress`` (default 1 each).
    """
    weights = [1] * len(calls) if weights is None else list(weights)
    if len(weights) != len(calls):
        raise ValueError(f"one weight per call: {len(weights)} weights, {len(calls)} calls")
    if backend.kind == "ray":
        return run_on_ray(function, calls, backend, progress, weights)
    if backend.jobs <= 1 or len(calls) <= 1:
        results = []
        for call, weight in zip(calls, weights):
            results.append(function(*call))
            if progress:
                progress(weight)
        return results
    with ProcessPoolExecutor(max_workers=min(backend.jobs, len(calls))) as pool:
        futures = [pool.submit(function, *call) for call in calls]
        results = []
        for future, weight in zip(futures, weights):
            results.append(future.result())
            if progress:
                progress(weight)
        return results


def connect_ray(backend: BackendConfig) -> None:
    """Join the cluster at ``backend.address``, or start a local instance with
    ``backend.jobs`` CPUs (all of this machine's for 0); nothing if this process already is
    connected."""
    import ray

    if ray.is_initialized():
        return
    if backend.address:
        ray.init(address=backend.address, logging_level=logging.WARNING)
        return
    for attempt in range(LOCAL_START_ATTEMPTS):
        try:
            ray.init(num_cpus=backend.jobs or None, include_dashboard=False,
                     logging_level=logging.WARNING)
            return
        except Exception as exc:  # Ray raises a bare Exception for a node that did not start
            ray.shutdown()
            if "timed out during startup" not in str(exc) or attempt + 1 == LOCAL_START_ATTEMPTS:
                raise


def disconnect_ray() -> None:
    """Leave the Ray cluster (and stop the local instance this process started), if any."""
    import ray

    if ray.is_initialized():
        ray.shutdown()


def ray_cpus(backend: BackendConfig) -> int:
    """The CPUs of the Ray cluster the backend connects to (connecting if needed)."""
    import ray

    connect_ray(backend)
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def run_on_ray(function: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
               backend: BackendConfig, progress: Progress | None,
               weights: Sequence[int]) -> list[Any]:
    """Every call as a Ray task (one CPU, retried ``max_retries`` times if its worker dies);
    progress as tasks finish, results in the order of the calls."""
    import ray

    connect_ray(backend)
    task = ray.remote(num_cpus=1, max_retries=backend.max_retries)(function)
    refs = [task.remote(*call) for call in calls]
    position = {ref: i for i, ref in enumerate(refs)}
    results: list[Any] = [None] * len(refs)
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            i = position[ref]
            results[i] = ray.get(ref)
            if progress:
                progress(weights[i])
    return results

"""Benchmark of the ROS learning loop: arm commands per second through DDS against in-process.

The same learner (seed, config, target, trials) three ways, in one run:

* **in-process**: :class:`~reach_rl_ros.node_logic.learner_loop.LearnerLoop` driven directly against
  the ARMAR-III environment (IK and FK in the loop, no messages) — the baseline;
* **DDS, separate processes**: arm_sim, kinematics and learner each in its own process, as in
  the integration tests; the clock runs from publishing the target to the last trial result;
* **DDS, one process**: the ``reach-rl demo`` graph (all nodes on one executor thread).

A learning step is one arm command (a proposed posture or a random retry), so the rate is
(steps + retries) / seconds. The trajectories through DDS can differ from in-process (the
kinematics node warm-starts its IK from the arm's current joints), so rates, not totals, are
compared.

    python bench/bench_ros_loop.py                 # 12 trials, prints a table, writes JSON
    python bench/bench_ros_loop.py --trials 3      # quick
    python bench/bench_ros_loop.py --real-time-factor 10   # fast simulation (sim time)

The arm moves at its URDF velocity limits and the kinematics node streams each IK result in
steps within them, so in wall time (``--real-time-factor 0``, the default) a learning step
takes as long as the motion; with ``--real-time-factor F`` arm_sim publishes /clock F times
faster than wall time and every node runs with use_sim_time (as ``reach-rl demo`` does).
    REACH_RL_ROS_EXECUTOR=single python bench/bench_ros_loop.py   # the Python executor

The nodes (both DDS ways) spin the executor of :func:`reach_rl_ros.nodes.make_executor`; the
table and the JSON name it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config import Armar3Config
from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.envs import Armar3Arm
from reach_rl_ros.node_logic.learner_loop import drive_in_process

ROOT = Path(__file__).resolve().parents[1]
GOAL = 200.0
"""Steps per second through DDS asked for by the product side."""
TRIAL_TIMEOUT_S = 600.0
"""Longest wall time a trial may take through DDS (a first trial is a 1000-step random walk,
at the URDF's pace about five minutes in wall time)."""
MODULES = {"arm_sim": "reach_rl_ros.nodes.arm_sim",
           "kinematics": "reach_rl_ros.nodes.kinematics_node",
           "learner": "reach_rl_ros.nodes.learner_node"}


def in_process(trials: int, seed: int) -> dict[str, Any]:
    config = LearnerNodeConfig(seed=seed, max_trials=trials)
    env = Armar3Arm(Armar3Config())
    started = time.perf_counter()
    _, results = drive_in_process(config, env, np.array(Armar3Config().target), trials)
    return _rates(results_dicts([dataclasses.asdict(r) for r in results]),
                  time.perf_counter() - started)


def results_dicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{"steps": int(r["steps"]), "retries": int(r["retries"]),
             "reached": bool(r["reached"])} for r in rows]


def _rates(rows: list[dict[str, Any]], seconds: float) -> dict[str, Any]:
    commands = sum(r["steps"] + r["retries"] for r in rows)
    return {"trials": len(rows), "steps": sum(r["steps"] for r in rows),
            "commands": commands, "seconds": seconds,
            "commands_per_second": commands / seconds if seconds > 0 else float("nan"),
            "steps_per_trial": [r["steps"] for r in rows]}


def separate_processes(trials: int, seed: int, domain: int,
                       real_time_factor: float = 0.0) -> dict[str, Any]:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    work = Path(tempfile.mkdtemp(prefix="bench_ros_loop_"))
    procs = []
    for name, module in MODULES.items():
        args = [sys.executable, "-m", module, "--ros-args", "--params-file",
                str(ROOT / "config" / f"{name}.yaml"), "--log-level", "error"]
        if real_time_factor > 0:
            args += ["-p", "use_sim_time:=true"]
            if name == "arm_sim":
                args += ["-p", "publish_clock:=true", "-p",
                         f"real_time_factor:={float(real_time_factor)!r}"]
        if name == "learner":
            args += ["-p", f"seed:={seed}", "-p", f"max_trials:={trials}", "-p",
                     f"weights_dir:={work}", "-p", "weights_file:=w.npz", "-p",
                     "load_on_start:=false"]
        log = (work / f"{name}.log").open("w")
        procs.append(subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT))
    context = Context()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bench_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    rows: list[dict[str, Any]] = []
    node.create_subscription(String, "learner/trial_result",
                             lambda m: rows.append(json.loads(m.data)), 10)
    pub = node.create_publisher(PoseStamped, "target_pose", 10)
    msg = PoseStamped()
    msg.header.frame_id = "base_link"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = Armar3Config().target
    try:
        deadline = time.monotonic() + 60.0
        while (pub.get_subscription_count() == 0 or node.count_publishers(
                "arm_parameter_states") == 0) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(1.0)  # let the arm's first states reach the learner
        started = time.perf_counter()
        pub.publish(msg)
        deadline = time.monotonic() + TRIAL_TIMEOUT_S * trials
        while len(rows) < trials and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        seconds = time.perf_counter() - started
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(timeout=20)
    if len(rows) < trials:
        raise RuntimeError(f"only {len(rows)} of {trials} trials through DDS (logs in {work})")
    return _rates(results_dicts(rows), seconds)


def one_process(trials: int, seed: int, real_time_factor: float = 0.0) -> dict[str, Any]:
    from reach_rl_ros.demo import run_demo

    out = Path(tempfile.mkdtemp(prefix="bench_demo_"))
    summary = run_demo(out, trials, seed, Armar3Config().target, timeout_s=TRIAL_TIMEOUT_S * trials,
                       quiet=True, real_time_factor=real_time_factor)
    rows = json.loads((out / "trials.json").read_text())["trials"]
    return _rates(results_dicts(rows), summary["seconds"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--domain", type=int, default=91, help="ROS_DOMAIN_ID for the run")
    parser.add_argument("--out", default=str(ROOT / "bench" / "ros_loop.json"))
    parser.add_argument("--real-time-factor", dest="real_time_factor", type=float,
                        default=0.0, help="fast simulation: sim seconds per wall second "
                        "(arm_sim publishes /clock, use_sim_time everywhere); 0: wall time")
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be at least 1")
    os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from reach_rl_ros.nodes import executor_kind

    executor = executor_kind()  # the node processes inherit the environment that decides it
    rows = {"in_process": in_process(args.trials, args.seed),
            "dds_separate_processes": separate_processes(args.trials, args.seed, args.domain,
                                                         args.real_time_factor),
            "dds_one_process": one_process(args.trials, args.seed, args.real_time_factor)}
    base = rows["in_process"]["commands_per_second"]
    clock = (f"fast simulation {args.real_time_factor:g}x" if args.real_time_factor > 0
             else "wall time")
    print(f"learner loop, ARMAR-III arm, seed {args.seed}, {args.trials} trials "
          f"(commands = steps + retries), nodes on the {executor} executor, {clock}")
    print(f"{'way':28s} {'commands':>9s} {'seconds':>8s} {'commands/s':>11s} "
          f"{'in-process / this':>18s}")
    for name, row in rows.items():
        ratio = base / row["commands_per_second"]
        row["overhead_vs_in_process"] = ratio
        row["seconds_per_trial"] = row["seconds"] / max(1, row["trials"])
        print(f"{name:28s} {row['commands']:9d} {row['seconds']:8.1f} "
              f"{row['commands_per_second']:11.0f} {ratio:17.2f}×")
    dds = rows["dds_separate_processes"]["commands_per_second"]
    print(f"goal: >= {GOAL:.0f} steps/s through DDS (separate processes): "
          f"{'met' if dds >= GOAL else 'NOT met'} ({dds:.0f})")
    data = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
            "trials": args.trials, "seed": args.seed, "executor": executor,
            "real_time_factor": args.real_time_factor,
            "goal_steps_per_second": GOAL,
            "results": rows}
    Path(args.out).write_text(json.dumps(data, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``reach-rl demo``: the whole ROS graph in one process, learning to reach on the simulated arm.

arm_sim, kinematics and learner (and with ``coached_trials`` the coach, its natural-posture
teacher leading the first trials) run as nodes of one executor (talking over DDS as they
would in separate processes), with the packaged defaults written to ``<out>/params.yaml`` and
passed as a params file. A small demo node publishes the target and prints every trial;
the learner saves its weights after each trial. By default the graph runs in fast
simulation: arm_sim publishes /clock at ``real_time_factor`` × wall time and every node has
``use_sim_time``, so the arm moves no faster than its URDF velocity limits (in sim time) and
learning stays fast; ``real_time_factor=0`` runs in wall time. At the end
``<out>/trials.json`` holds the trial results and ``<out>/learning_curve.png`` the steps
per trial beside the shortest path.

With ``next_targets`` (``reach-rl demo --any-target K``) the learner runs in ``target_mode:
field`` and the demo node publishes the targets in turn, ``trials`` trials each: what it
learned for the first ones carries to the next (the summary counts the first trials of the
targets after the first).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reach_rl_ros.config.params_file import params_yaml

DEMO_REAL_TIME_FACTOR = 10.0
"""Sim seconds per wall second of the demo's fast simulation."""
FIELD_HAND_OVER = 0.05
"""coaching.hand_over_below of the any-target demo (docs/DECISIONS.md)."""


def write_params(out: Path) -> Path:
    """The nodes' default params files in one (one top-level key per node, not config/'s
    ``/**``: the nodes' parameters differ, e.g. the learner's and the coach's weights_file)."""
    path = out / "params.yaml"
    path.write_text("\n".join(params_yaml(name, section=name)
                              for name in ("arm_sim", "kinematics", "learner", "coach")))
    return path


def ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def run_demo(out: Path, trials: int, seed: int, target: Sequence[float], timeout_s: float,
             max_joint_speed: float = 0.0, quiet: bool = False,
             quiet_kinematics: bool = True, coached_trials: int = 0,
             real_time_factor: float = DEMO_REAL_TIME_FACTOR,
             next_targets: Sequence[Sequence[float]] = ()) -> dict[str, Any]:
    """Run the graph until ``trials`` trials are done for every target (or ``timeout_s``);
    returns the summary.

    With ``coached_trials`` the coach node runs too and the learner starts in coached mode
    for that many trials (then learns alone; with ``next_targets``, the coach leads only
    targets the field does not know the way to, that many trials each)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from reach_rl_ros.nodes import STATE_QOS, make_executor
    from reach_rl_ros.nodes.arm_sim import ArmSimNode
    from reach_rl_ros.nodes.coach_node import CoachNode
    from reach_rl_ros.nodes.kinematics_node import KinematicsNode
    from reach_rl_ros.nodes.learner_node import LearnerNode

    out.mkdir(parents=True, exist_ok=True)
    overrides = {"seed": seed, "max_trials": trials, "weights_dir": str(out.resolve()),
                 "weights_file": "weights.npz",
                 "load_on_start": False, "max_joint_speed": float(max_joint_speed)}
    if real_time_factor > 0:
        overrides.update({"use_sim_time": True, "publish_clock": True,
                          "real_time_factor": float(real_time_factor)})
    if coached_trials:
        overrides.update({"mode": "coached", "coaching.trials": int(coached_trials)})
    targets = [list(map(float, target)), *(list(map(float, t)) for t in next_targets)]
    if next_targets:
        overrides["target_mode"] = "field"
        if coached_trials:  # where the coach stops short, the learner finishes the trial
            overrides["coaching.hand_over_below"] = FIELD_HAND_OVER
    args = ["--ros-args", "--params-file", str(write_params(out))]
    if quiet_kinematics:  # its refusals beyond the joint limits are routine while learning
        args += ["--log-level", "kinematics:=error"]
    for name, value in overrides.items():
        args += ["-p", f"{name}:={ros_value(value)}"]
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    results: list[dict[str, Any]] = []
    started = time.monotonic()
    nodes: list[Node] = []
    executor = make_executor(context)  # the events executor when rclpy has it
    try:
        nodes = [ArmSimNode(context=context), KinematicsNode(context=context),
                 LearnerNode(context=context)]
        if coached_trials:
            nodes.append(CoachNode(context=context))
        probe = Node("reach_rl_demo", context=context)
        nodes.append(probe)
        target_pub = probe.create_publisher(PoseStamped, "target_pose", 10)

        def pose(position: Sequence[float]) -> PoseStamped:
            msg = PoseStamped()
            msg.header.frame_id = "base_link"
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
            msg.pose.orientation.w = 1.0
            return msg

        def on_result(message: String) -> None:
            data = json.loads(message.data)
            results.append(data)
            if not quiet:
                print(f"trial {data['trial']:3d} ({data['phase']}): {data['steps']:4d} steps "
                      f"{'reached' if data['reached'] else 'limit ran out'}"
                      f" (path limit {data['path_limit']}, {data['retries']} retries), "
                      f"{time.monotonic() - started:6.1f} s", flush=True)

        probe.create_subscription(String, "learner/trial_result", on_result, 10)
        # The target goes out once the kinematics has a joint state: a start command before
        # that is dropped, and the learner repeats it only after step_timeout_s.
        arm_ready = [False]

        def on_state(message: JointState) -> None:
            arm_ready[0] = True

        probe.create_subscription(JointState, "arm_parameter_states", on_state, STATE_QOS)
        for node in nodes:
            executor.add_node(node)
        sent = 0  # targets published; each once (a new target restarts learning)
        total = trials * len(targets)
        while len(results) < total and time.monotonic() - started < timeout_s:
            if (sent < len(targets) and len(results) >= trials * sent and arm_ready[0]
                    and target_pub.get_subscription_count() > 0):
                target_pub.publish(pose(targets[sent]))
                if sent and not quiet:
                    print(f"next target {targets[sent]}", flush=True)
                sent += 1
            executor.spin_once(timeout_sec=0.05)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()  # the learner saves its weights here
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    seconds = time.monotonic() - started
    summary = summarise_demo(results, trials * len(targets), seconds, target)
    if next_targets:
        summary["targets"] = summarise_targets(results, targets, trials)
    (out / "trials.json").write_text(json.dumps({"summary": summary, "trials": results},
                                                indent=1))
    plot_learning_curve(results, summary, out / "learning_curve.png")
    return summary


def summarise_demo(results: list[dict[str, Any]], trials: int, seconds: float,
                   target: Sequence[float]) -> dict[str, Any]:
    from reach_rl_ros.config import ExperimentConfig
    from reach_rl_ros.config.nodes import LearnerNodeConfig
    from reach_rl_ros.experiments.protocol import shortest_path_for

    config = ExperimentConfig(env="armar3").with_overrides(
        {"armar3.target": [float(v) for v in target]})
    optimal = shortest_path_for(config).steps(LearnerNodeConfig().action.step_length)
    steps = np.array([r["steps"] for r in results], dtype=float)
    reached = np.array([r["reached"] for r in results], dtype=bool)
    last = slice(max(0, len(results) - 10), None)
    moves = int(sum(r["steps"] + r["retries"] for r in results))
    return {
        "trials_done": len(results), "trials_asked": trials,
        "finished": len(results) >= trials,
        "seconds": seconds, "arm_commands_per_second": moves / seconds if seconds else 0.0,
        "optimal_steps": optimal,
        "reached_last_10": float(reached[last].mean()) if results else float("nan"),
        "mean_steps_reached_last_10": (float(steps[last][reached[last]].mean())
                                       if reached[last].any() else float("nan")),
        "first_reached_trial": (int(np.argmax(reached)) + 1) if reached.any() else None,
    }


def summarise_targets(results: list[dict[str, Any]], targets: list[list[float]],
                      trials: int) -> dict[str, Any]:
    """Per target its first trial against its shortest path; and over the targets after the
    first (met first with what the others taught): how often that first trial reached."""
    from reach_rl_ros.config import ExperimentConfig
    from reach_rl_ros.config.nodes import LearnerNodeConfig
    from reach_rl_ros.experiments.protocol import shortest_path_for

    rows = []
    step = LearnerNodeConfig().action.step_length
    for k, position in enumerate(targets):
        done = results[k * trials:(k + 1) * trials]
        if not done:
            break
        config = ExperimentConfig(env="armar3").with_overrides({"armar3.target": position})
        optimal = shortest_path_for(config).steps(step)
        rows.append({"target": position, "optimal_steps": optimal,
                     "first_steps": int(done[0]["steps"]),
                     "first_reached": bool(done[0]["reached"]),
                     "first_over_optimal": done[0]["steps"] / optimal,
                     "reached": [bool(r["reached"]) for r in done]})
    later = [r["first_reached"] for r in rows[1:]]
    return {"per_target": rows, "trials_per_target": trials,
            "first_trial_reached_after_the_first_target": (
                float(np.mean(later)) if later else None)}


def plot_learning_curve(results: list[dict[str, Any]], summary: dict[str, Any],
                        path: Path) -> None:
    from reach_rl_ros.experiments.plots import pyplot, trial_bars

    if not results:
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.6))
    steps = np.array([r["steps"] for r in results])
    reached = np.array([r["reached"] for r in results])
    trial_bars(ax, steps, reached, None,
               f"reach-rl demo: ARMAR-III arm over ROS 2 ({len(results)} trials, "
               f"{summary['seconds']:.0f} s)")
    if "targets" in summary:  # one shortest path per target, and where each began
        per = summary["targets"]["trials_per_target"]
        for k, row in enumerate(summary["targets"]["per_target"]):
            if k:
                ax.axvline(k * per + 0.5, color="tab:red", lw=0.8, ls="--")
            ax.hlines(row["optimal_steps"], k * per + 0.5, (k + 1) * per + 0.5,
                      color="tab:blue", ls=":", lw=1.2)
        ax.text(0.8, ax.get_ylim()[1] * 0.6, "dashed: a new target; dotted: its shortest "
                "path", color="tab:red", fontsize=8)
    else:
        ax.axhline(summary["optimal_steps"], color="tab:blue", ls=":", lw=1.2)
        ax.text(0.8, summary["optimal_steps"] * 1.08, f"shortest path "
                f"{summary['optimal_steps']:.1f} steps", color="tab:blue", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

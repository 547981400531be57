"""The learner node in its own process, with arm_sim and kinematics: learning over topics,
run-time parameters, reset/save/load, resuming after a restart, and bad messages."""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import rosgraph
from geometry_msgs.msg import PoseStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph import Inbox, Probe, RosGraph
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, Int32, String
from visualization_msgs.msg import Marker, MarkerArray

from reach_rl_ros.config import Armar3Config

pytestmark = pytest.mark.ros

TARGET = Armar3Config().target
OPTIMAL_STEPS = 7.9  # reach-rl task --env armar3, step 400 (docs/RESULTS.md)



def target_pose(position=TARGET, frame: str = "base_link") -> PoseStamped:
    return rosgraph.target_pose(position, frame)


def start_graph(graph: RosGraph, weights: Path, **learner: object) -> Inbox:
    graph.fast_simulation()  # the arm at its URDF velocity limits, in sim time
    graph.start("arm_sim")
    graph.start("kinematics")
    graph.start("learner", params={"weights_dir": str(weights.parent),
                                   "weights_file": weights.name, **learner})
    return graph.probe.subscribe(String, "learner/trial_result")


def publish_target(probe: Probe, msg: PoseStamped | None = None) -> None:
    pub = probe.publisher(PoseStamped, "target_pose")
    assert probe.wait_for_subscribers(pub, timeout=20.0), "the learner does not listen"
    pub.publish(msg or target_pose())


def trials(inbox: Inbox) -> list[dict]:
    return [json.loads(m.data) for m in inbox.messages]


def wait_trials(probe: Probe, inbox: Inbox, count: int, timeout: float = 360.0) -> list[dict]:
    """The first ``count`` trial results (``timeout``: a hang guard, not a speed goal)."""
    assert probe.spin_until(lambda: len(inbox) >= count, timeout), \
        f"only {len(inbox)} of {count} trials within {timeout} s"
    return trials(inbox)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_arm_learns_to_reach_over_topics(graph: RosGraph, tmp_path: Path,
                                             seed: int) -> None:
    """Each node in its own process; within 12 trials the learner reaches the target reliably
    and near the shortest path (a random walk would need hundreds of steps)."""
    inbox = start_graph(graph, tmp_path / "w.npz", seed=seed, max_trials=12)
    fields = graph.probe.subscribe(MarkerArray, "learner/vector_field")
    metrics = {name: graph.probe.subscribe(kind, f"learner/trial_{name}")
               for name, kind in (("steps", Int32), ("reached", Bool), ("return", Float64),
                                  ("path_limit", Int32))}
    publish_target(graph.probe)
    results = wait_trials(graph.probe, inbox, 12)
    assert graph.probe.spin_until(lambda: len(fields) >= 12, timeout=10.0)
    check_plottable_metrics(graph.probe, metrics, results)
    check_late_visualisation(graph.probe, results)
    arrows = [m for m in fields.last.markers
              if m.type == Marker.ARROW and m.action == Marker.ADD]
    assert len(arrows) == results[-1]["steps"]  # one per step of the last trial
    assert all(m.header.frame_id == "base_link" and len(m.points) == 2 for m in arrows)
    assert [r["trial"] for r in results] == list(range(1, 13))
    assert {"trial", "phase", "steps", "reached", "path_limit", "return"} <= set(results[0])
    last = results[-4:]
    assert sum(r["reached"] for r in last) >= 2, [(r["steps"], r["reached"]) for r in results]
    # in-process, the default learner's trials 9-12 take 15-35 steps on seeds 0 and 1 (its
    # best at most 24, 3.0 x the shortest path)
    assert min(r["steps"] for r in last if r["reached"]) <= 4 * OPTIMAL_STEPS, results
    assert (tmp_path / "w.npz").is_file()  # autosaved


def check_plottable_metrics(probe: Probe, metrics: dict[str, Inbox],
                            results: list[dict]) -> None:
    """One plain number per trial on each learner/trial_* topic, equal to the JSON's."""
    assert probe.spin_until(lambda: all(len(i) >= len(results) for i in metrics.values()),
                            timeout=10.0), {k: len(v) for k, v in metrics.items()}
    for name, inbox in metrics.items():
        values = [m.data for m in inbox.messages]
        if name == "return":
            np.testing.assert_allclose(values, [r["return"] for r in results])
        else:
            assert values == [r[name] for r in results], name


def check_late_visualisation(probe: Probe, results: list[dict]) -> None:
    """A subscriber that comes after everything was published (an RViz started late) still
    gets the target sphere and the vector field, with the learned policy in it."""
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    target = probe.subscribe(Marker, "learner/target_marker", latched)
    field = probe.subscribe(MarkerArray, "learner/vector_field", latched)
    assert probe.spin_until(lambda: len(target) and len(field), timeout=10.0), \
        (len(target), len(field))
    sphere = target.last
    assert sphere.type == Marker.SPHERE and sphere.header.frame_id == "base_link"
    p = sphere.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], TARGET)
    assert sphere.scale.x > 0
    markers = field.last.markers
    assert markers[0].action == Marker.DELETEALL
    arrows = [m for m in markers if m.type == Marker.ARROW and m.action == Marker.ADD]
    assert len(arrows) == results[-1]["steps"]
    policy = [m for m in markers if m.ns == "policy"]
    if any(r["reached"] for r in results):  # learning kept: the policy is drawn
        assert len(policy) == 1 and policy[0].type == Marker.LINE_LIST
        assert policy[0].points and len(policy[0].points) % 2 == 0
        assert all(m.header.frame_id == "base_link" for m in policy)


def _lifecycle(probe: Probe, transition: int) -> bool:
    client = probe.node.create_client(ChangeState, "learner/change_state")
    assert probe.spin_until(client.service_is_ready, 20.0), "no learner/change_state"
    future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
    assert probe.spin_until(future.done, 10.0)
    probe.node.destroy_client(client)
    return bool(future.result().success)


def _learner_topics(probe: Probe) -> set[str]:
    """The topics the learner node subscribes (asked of the graph by node name)."""
    try:
        found = probe.node.get_subscriber_names_and_types_by_node("learner", "/")
    except Exception:  # NodeNameNonExistentError: not discovered yet
        return set()
    return {name for name, _ in found}


def _lifecycle_state(probe: Probe) -> int:
    client = probe.node.create_client(GetState, "learner/get_state")
    assert probe.spin_until(client.service_is_ready, 20.0), "no learner/get_state"
    future = client.call_async(GetState.Request())
    assert probe.spin_until(future.done, 10.0)
    probe.node.destroy_client(client)
    return int(future.result().current_state.id)


def test_a_managed_learner_commands_only_while_active(graph: RosGraph, tmp_path: Path
                                                      ) -> None:
    """With autostart false the learner waits unconfigured; it commands the arm only once
    configured and activated through ~/change_state; deactivated it stops commanding and
    stays up (its services answer); activated again it goes on; cleanup saves."""
    probe = graph.probe
    weights = tmp_path / "w.npz"
    inbox = start_graph(graph, weights, autostart=False, seed=1)
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command")
    assert _lifecycle_state(probe) == State.PRIMARY_STATE_UNCONFIGURED
    probe.spin_for(1.0)
    assert "/target_pose" not in _learner_topics(probe)  # nothing before configure
    assert not commands.messages

    assert _lifecycle(probe, Transition.TRANSITION_CONFIGURE)
    assert _lifecycle_state(probe) == State.PRIMARY_STATE_INACTIVE
    assert probe.spin_until(lambda: "/target_pose" in _learner_topics(probe), 10.0)
    publish_target(probe)  # subscribed now, but inactive: no command
    probe.spin_for(1.5)
    assert not commands.messages and not inbox.messages

    assert _lifecycle(probe, Transition.TRANSITION_ACTIVATE)
    assert probe.spin_until(lambda: len(commands) > 0, timeout=20.0)
    wait_trials(probe, inbox, 1)

    assert _lifecycle(probe, Transition.TRANSITION_DEACTIVATE)
    assert _lifecycle_state(probe) == State.PRIMARY_STATE_INACTIVE
    probe.spin_for(0.5)  # what was in flight
    sent, done = len(commands), len(inbox)
    probe.spin_for(2.0)
    assert (len(commands), len(inbox)) == (sent, done)
    ok, message = probe.trigger("learner/save")  # alive and answering
    assert ok, message

    assert _lifecycle(probe, Transition.TRANSITION_ACTIVATE)
    assert probe.spin_until(lambda: len(commands) > sent, timeout=20.0)
    assert _lifecycle(probe, Transition.TRANSITION_DEACTIVATE)
    weights.unlink()
    assert _lifecycle(probe, Transition.TRANSITION_CLEANUP)
    assert _lifecycle_state(probe) == State.PRIMARY_STATE_UNCONFIGURED
    assert weights.is_file()  # cleanup saved (autosave)
    assert probe.spin_until(lambda: "/target_pose" not in _learner_topics(probe), 10.0)


def test_parameters_services_and_restart(graph: RosGraph, tmp_path: Path) -> None:
    probe = graph.probe
    weights = tmp_path / "w.npz"
    inbox = start_graph(graph, weights, seed=2)
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command")
    publish_target(probe)
    wait_trials(probe, inbox, 4)

    # A parameter set through set_parameters changes behaviour: idle stops the trials ...
    assert probe.set_parameters("learner", {"mode": "idle"})[0].successful
    probe.spin_for(0.5)
    count, sent = len(inbox), len(commands)
    probe.spin_for(1.5)
    assert (len(inbox), len(commands)) == (count, sent)
    # ... and learn starts them again.
    assert probe.set_parameters("learner", {"mode": "learn"})[0].successful
    wait_trials(probe, inbox, count + 2)

    # Bad values are refused with a reason; good ones are taken.
    refused = probe.set_parameters("learner", {"action.step_length": -5.0})[0]
    assert not refused.successful and "step_length" in refused.reason
    refused = probe.set_parameters("learner", {"mode": "dance"})[0]
    assert not refused.successful and "mode" in refused.reason
    assert not probe.set_parameters("learner", {"kernels.count": 10})[0].successful
    assert probe.set_parameters("learner", {"learning.learning_rate": 0.8})[0].successful
    assert probe.get_parameters("learner", ["learning.learning_rate"]) == {
        "learning.learning_rate": 0.8}

    # save / reset / load round-trip the weights.
    ok, message = probe.trigger("learner/save")
    assert ok, message
    with np.load(weights) as data:
        learned = data["weights"].copy()
    assert np.abs(learned).sum() > 0
    kept = tmp_path / "kept.npz"
    shutil.copy(weights, kept)
    assert probe.trigger("learner/reset")[0]
    assert probe.trigger("learner/save")[0]
    with np.load(weights) as data:
        assert not data["weights"].any()
    assert probe.set_parameters("learner", {"weights_file": "junk.npz"}
                                )[0].successful
    (tmp_path / "junk.npz").write_bytes(b"junk")
    ok, message = probe.trigger("learner/load")
    assert not ok and "nothing lost" in message
    assert probe.set_parameters("learner", {"weights_file": kept.name})[0].successful
    ok, message = probe.trigger("learner/load")
    assert ok, message
    assert probe.set_parameters("learner", {"weights_file": weights.name,
                                            "mode": "idle"})[0].successful
    assert probe.trigger("learner/save")[0]
    with np.load(weights) as data:
        np.testing.assert_array_equal(data["weights"], learned)

    # A learner restarted mid-run resumes from the saved weights.
    learner = next(node for node in graph.nodes if node.name == "learner")
    done = trials(inbox)[-1]["trial"]
    assert learner.stop() == 0
    graph.nodes.remove(learner)
    restarted = graph.start("learner", params={"weights_dir": str(tmp_path),
                                               "weights_file": weights.name, "seed": 2})
    assert restarted.wait_for_log("resumed from", timeout=20.0), restarted.log()
    before = len(inbox)
    publish_target(probe)
    wait_trials(probe, inbox, before + 2)
    after = trials(inbox)[before:]
    assert after[0]["trial"] > done - 1  # the trial count carried over
    assert any(r["reached"] and r["steps"] <= 5 * OPTIMAL_STEPS for r in after), after


def test_bad_messages_are_dropped_and_the_node_stays_up(graph: RosGraph,
                                                        tmp_path: Path) -> None:
    probe = graph.probe
    learner = graph.start("learner", params={"weights_dir": str(tmp_path),
                                             "weights_file": "w.npz"})
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command")
    target = probe.publisher(PoseStamped, "target_pose")
    states = probe.publisher(JointState, "arm_parameter_states")
    hands = probe.publisher(PoseStamped, "hand_pose")
    assert probe.wait_for_subscribers(target, timeout=20.0)
    assert probe.wait_for_subscribers(states) and probe.wait_for_subscribers(hands)
    target.publish(target_pose(frame="world"))
    target.publish(target_pose(position=(0.62, math.nan, 1.4)))
    bad = JointState()
    bad.name = ["upper_arm_elevation", "upper_arm_yaw"]
    bad.position = [0.1, 0.2]
    states.publish(bad)
    assert learner.wait_for_log("lacks", timeout=10.0), learner.log()
    probe.spin_for(2.2)  # the warning about dropped states is throttled to one per 2 s
    nan = JointState()
    nan.name = ["upper_arm_elevation", "upper_arm_yaw", "forearm_elevation", "forearm_yaw"]
    nan.position = [0.1, math.nan, 0.2, 0.3]
    states.publish(nan)
    hands.publish(target_pose(frame="map"))
    for text in ("dropped target_pose in frame 'world'", "not finite", "must be finite",
                 "dropped hand_pose in frame 'map'"):
        assert learner.wait_for_log(text, timeout=10.0), (text, learner.log())
    assert not commands.messages  # no target was taken, so nothing was commanded
    assert learner.running
    assert probe.trigger("learner/reset")[0]  # still answering
    target.publish(target_pose())
    assert probe.spin_until(lambda: commands.messages, timeout=10.0)  # a good one is taken


def _bad_weights(good: Path, bad: Path) -> None:
    """``good`` with path_limits that are not numbers: a file that once passed the checks and
    aborted the running trial before it was refused."""
    import io
    import zipfile

    with np.load(good, allow_pickle=False) as data:
        parts = {name: data[name].copy() for name in data.files}
    meta = json.loads(str(parts["meta"]))
    meta["path_limits"] = ["x"] * len(meta["targets"])
    parts["meta"] = np.array(json.dumps(meta))
    with zipfile.ZipFile(bad, "w") as archive:
        for name, value in parts.items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, value)
            archive.writestr(f"{name}.npy", buffer.getvalue())


def test_a_refused_load_or_name_changes_nothing(graph: RosGraph, tmp_path: Path) -> None:
    """A bad file mid-trial: refused with its reason, the trial goes on (the node once died
    on the next measurement); names that are not plain file names are refused."""
    probe = graph.probe
    weights = tmp_path / "w.npz"
    # autosave off: a trial ending before the load would overwrite bad.npz with good weights
    # (seen under load: "loaded bad.npz ... 3 trials")
    inbox = start_graph(graph, weights, seed=3, autosave=False)
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command")
    publish_target(probe)
    wait_trials(probe, inbox, 2)
    assert probe.trigger("learner/save")[0]
    _bad_weights(weights, tmp_path / "bad.npz")
    assert probe.set_parameters("learner", {"weights_file": "bad.npz"})[0].successful
    sent = len(commands)
    assert probe.spin_until(lambda: len(commands) >= sent + 2, timeout=20.0)  # mid-trial
    ok, message = probe.trigger("learner/load")
    assert not ok and "nothing lost" in message and "meta.path_limits" in message, message
    done = len(inbox)
    results = wait_trials(probe, inbox, done + 2)
    assert [r["trial"] for r in results] == list(range(1, done + 3))
    for name in ("", "../w.npz", "sub/w.npz", str(tmp_path / "w.npz")):
        refused = probe.set_parameters("learner", {"weights_file": name})[0]
        assert not refused.successful and "weights_file" in refused.reason, (name, refused)
    assert not probe.set_parameters("learner", {"weights_dir": "/tmp"})[0].successful
    assert probe.trigger("learner/save")[0]  # still bad.npz: a plain name in weights_dir
    learner = next(node for node in graph.nodes if node.name == "learner")
    assert learner.running


def test_a_learner_killed_mid_trial_resumes_from_its_last_save(graph: RosGraph,
                                                               tmp_path: Path) -> None:
    from reach_rl_ros.learners.weights import read_weights

    probe = graph.probe
    weights = tmp_path / "w.npz"
    inbox = start_graph(graph, weights, seed=4)
    commands = probe.subscribe(Float64MultiArray, "arm_parameter_command")
    publish_target(probe)
    wait_trials(probe, inbox, 3)
    sent = len(commands)
    assert probe.spin_until(lambda: len(commands) >= sent + 4, timeout=20.0)  # mid-trial
    learner = next(node for node in graph.nodes if node.name == "learner")
    learner.process.kill()
    assert learner.process.wait(timeout=10) == -9
    graph.nodes.remove(learner)
    probe.spin_for(0.3)  # results on the way
    finished = len(inbox)
    data = read_weights(weights)  # whole, whatever the moment
    saved = data.trials[data.targets.index(data.meta["current_target"])]
    assert finished - 1 <= saved <= finished, (saved, finished)
    restarted = graph.start("learner", params={"weights_dir": str(tmp_path),
                                               "weights_file": weights.name, "seed": 4})
    assert restarted.wait_for_log(f"{saved} trials", timeout=20.0), restarted.log()
    inbox.clear()
    # The killed learner's subscription stays matched until its DDS lease runs out, so a
    # target published once may reach only the dead one: publish until the new one hears it.
    pub = probe.publisher(PoseStamped, "target_pose")
    deadline = time.monotonic() + 20.0
    while "learning for it" not in restarted.log() and time.monotonic() < deadline:
        pub.publish(target_pose())
        probe.spin_for(0.5)
    assert "learning for it" in restarted.log(), restarted.log()
    after = wait_trials(probe, inbox, 2)
    assert [r["trial"] for r in after] == [saved + 1, saved + 2], after


def test_a_weights_file_that_does_not_fit_fails_configure(tmp_path: Path) -> None:
    """In-process: with autostart the constructor raises the startup error (``run`` exits
    with 1); without, configure fails, the node stays unconfigured and configures once the
    file is moved away."""
    import rclpy
    from rclpy.context import Context
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from reach_rl_ros.nodes.learner_node import LearnerNode
    from reach_rl_ros.nodes.parameters import ParameterStartupError

    (tmp_path / "w.npz").write_bytes(b"not a weights file")
    context = Context()
    rclpy.init(args=["--ros-args", "--disable-external-lib-logs"], context=context,
               domain_id=rosgraph.next_domain_id())
    params = [Parameter("weights_dir", value=str(tmp_path)),
              Parameter("weights_file", value="w.npz")]
    try:
        with pytest.raises(ParameterStartupError, match="cannot resume"):
            LearnerNode(context=context, parameter_overrides=params)
        node = LearnerNode(context=context, parameter_overrides=[
            *params, Parameter("autostart", value=False)])
        try:
            assert node.loop is None
            assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
            assert node.loop is None and node.status_values() == {"lifecycle": "unconfigured"}
            (tmp_path / "w.npz").unlink()
            assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
            assert node.loop is not None and not node.loop.enabled
            assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
            assert node.loop.enabled and node.status_values()["lifecycle"] == "active"
            assert node.trigger_shutdown() == TransitionCallbackReturn.SUCCESS
            assert node.loop is None and (tmp_path / "w.npz").is_file()  # saved on the way
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

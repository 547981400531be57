"""The coach node in its own process: teacher steps over topics, its parameters and bad input,
and the four-process graph in which coaching speeds up learning alone."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import rosgraph
from geometry_msgs.msg import PoseStamped
from rosgraph import Inbox, Probe, RosGraph
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from reach_rl_ros.coaching.protocol import convergence_trial
from reach_rl_ros.config import Armar3Config, ExperimentConfig
from reach_rl_ros.config.nodes import CoachNodeConfig, LearnerNodeConfig
from reach_rl_ros.experiments.protocol import make_env
from reach_rl_ros.learners.agent import ReachingAgent, run_trials
from reach_rl_ros.learners.weights import target_key
from reach_rl_ros.node_logic.coach import CoachLoop
from reach_rl_ros.node_logic.inputs import labelled_stamp
from reach_rl_ros.node_logic.kinematics import NodeArm
from reach_rl_ros.node_logic.learner_loop import drive_in_process
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES

pytestmark = pytest.mark.ros

TARGET = Armar3Config().target
START = np.radians(Armar3Config().start_deg)



def target_pose(position=TARGET, frame: str = "base_link") -> PoseStamped:
    return rosgraph.target_pose(position, frame)


def parameter_states(radians: np.ndarray, order: tuple[int, ...] = (0, 1, 2, 3)) -> JointState:
    msg = JointState()
    msg.name = [PARAMETER_NAMES[i] for i in order]
    msg.position = [float(radians[i]) for i in order]
    return msg


def expected_step(config: CoachNodeConfig, radians: np.ndarray) -> np.ndarray:
    loop = CoachLoop(config)
    loop.set_target(np.array(TARGET))
    step = loop.step_radians(radians)
    assert step is not None
    return step


def _talk_to_coach(probe: Probe) -> tuple:
    target = probe.publisher(PoseStamped, "target_pose")
    states = probe.publisher(JointState, "arm_parameter_states")
    assert probe.wait_for_subscribers(target, timeout=20.0), "the coach does not listen"
    assert probe.wait_for_subscribers(states)
    return target, states, probe.subscribe(Float64MultiArray, "coach_command")


def stream_until_answered(probe: Probe, states, msg: JointState, commands: Inbox,
                          timeout: float = 10.0) -> bool:
    """Publish a state every 50 ms (as the arm's 100 Hz stream would) until the coach answers;
    a single message could arrive before the coach has the target and go unanswered."""
    count = len(commands)
    deadline = timeout / 0.05
    while len(commands) <= count and deadline > 0:
        states.publish(msg)
        probe.spin_for(0.05)
        deadline -= 1
    return len(commands) > count


def test_the_coach_answers_each_new_state_with_the_teachers_step(graph: RosGraph,
                                                                 tmp_path: Path) -> None:
    probe = graph.probe
    coach = graph.start("coach")
    target, states, commands = _talk_to_coach(probe)
    target.publish(target_pose())
    first = parameter_states(START, order=(2, 0, 3, 1))  # looked up by name
    first.header.stamp.sec, first.header.stamp.nanosec = 7, 250
    assert stream_until_answered(probe, states, first, commands), coach.log()
    np.testing.assert_allclose(commands.last.data, expected_step(CoachNodeConfig(), START))
    assert labelled_stamp(commands.last) == (7, 250)  # names the state it answers
    moved = START + np.radians([3.0, -2.0, 0.0, 1.0])
    assert stream_until_answered(probe, states, parameter_states(moved), commands)
    np.testing.assert_allclose(commands.last.data, expected_step(CoachNodeConfig(), moved))

    # Bad input is dropped with a reason; bad parameters are refused; the node stays up.
    target.publish(target_pose(frame="world"))
    target.publish(target_pose(position=(0.62, math.nan, 1.4)))
    bad = JointState()
    bad.name, bad.position = ["upper_arm_elevation"], [0.1]
    states.publish(bad)
    for text in ("dropped target_pose in frame 'world'", "not finite", "lacks"):
        assert coach.wait_for_log(text, timeout=10.0), (text, coach.log())
    refused = probe.set_parameters("coach", {"source": "policy", "weights_dir": str(tmp_path),
                                             "weights_file": "none.npz"})[0]
    assert not refused.successful and "no weights file" in refused.reason
    refused = probe.set_parameters("coach", {"step_length": -1.0})[0]
    assert not refused.successful
    assert probe.set_parameters("coach", {"step_length": 125.0})[0].successful
    assert stream_until_answered(probe, states, parameter_states(START), commands)
    np.testing.assert_allclose(commands.last.data,
                               expected_step(CoachNodeConfig(step_length=125.0), START))
    assert coach.running


def test_a_policy_coach_steps_along_a_saved_policy(graph: RosGraph, tmp_path: Path) -> None:
    cfg = ExperimentConfig(env="armar3")
    agent = ReachingAgent(0, 4, cfg.kernels, cfg.action, cfg.learning, cfg.reward,
                          cfg.path_limit)
    agent.target = target_key(np.array(TARGET), 0.01)
    run_trials(agent, make_env(cfg), 3)
    weights = tmp_path / "teacher.npz"
    agent.save(weights)
    policy = CoachNodeConfig(source="policy", weights_dir=str(tmp_path),
                             weights_file=weights.name)
    probe = graph.probe
    graph.start("coach", params={"source": "policy", "weights_dir": str(tmp_path),
                                 "weights_file": weights.name})
    target, states, commands = _talk_to_coach(probe)
    target.publish(target_pose())
    assert stream_until_answered(probe, states, parameter_states(START), commands)
    np.testing.assert_allclose(commands.last.data, expected_step(policy, START))


def test_a_coach_without_its_policy_file_does_not_start(graph: RosGraph, tmp_path: Path) -> None:
    coach = graph.start("coach", params={"source": "policy", "weights_dir": str(tmp_path),
                                         "weights_file": "missing.npz"},
                        check_exit=False)
    assert coach.wait(timeout=30.0) == 1
    assert "no weights file" in coach.log(), coach.log()


def _trials(inbox: Inbox) -> list[dict]:
    return [json.loads(m.data) for m in inbox.messages]


def _learn(graph: RosGraph, weights: Path, trials: int, **params: object) -> list[dict]:
    """One learner's trials on a graph of its own: a fresh arm_sim, kinematics and coach
    (so it starts where the in-process loop starts, and nothing of an earlier run's arm
    posture seeds its inverse kinematics), all stopped afterwards."""
    probe = graph.probe
    inbox = probe.subscribe(String, "learner/trial_result")
    others = [graph.start(name) for name in ("arm_sim", "kinematics", "coach")]
    learner = graph.start("learner", params={"weights_dir": str(weights.parent),
                                             "weights_file": weights.name, "max_trials": trials,
                                             **params})
    # the learner sees the coach (discovery takes a moment; before that it would learn alone)
    assert learner.wait_for_log("coach_command has 1 publisher", timeout=20.0), learner.log()
    pub = probe.publisher(PoseStamped, "target_pose")
    assert probe.wait_for_subscribers(pub, timeout=20.0, count=2)  # learner and coach
    pub.publish(target_pose())
    assert probe.spin_until(lambda: len(inbox) >= trials, timeout=360.0), (  # a hang guard
        len(inbox), learner.log()[-3000:])
    trials_done = _trials(inbox)
    for node in (learner, *others):
        assert node.stop() == 0, node.log()[-3000:]
        graph.nodes.remove(node)
    return trials_done


@pytest.mark.parametrize("seed", [2, 8])
def test_coached_trials_over_topics_are_the_in_process_ones_and_speed_up_learning(
        graph: RosGraph, tmp_path: Path, seed: int) -> None:
    """arm_sim, kinematics, coach (natural posture) and learner in four processes, in fast
    simulation with the arm at its URDF velocity limits: five coached trials, then alone, and
    the same seed alone from the start. The run alone and the five coached trials are, trial for
    trial, the loop driven in-process against an arm that jumps
    (node_logic.learner_loop.drive_in_process on the kinematics node's logic, NodeArm; on a
    quiet machine all 11 coached trials of seed 2 were the in-process ones), and after them the
    coached learner converges (3 reached in a row) sooner than the one alone, or both at once
    with the coached one in fewer steps. The free trials after coaching are not held to the
    in-process ones: seed 2's first (95 steps and 11 constraint retries in-process) took 96
    steps over DDS in a fresh-clone CI run and 90 when run right after the Ray and ROS benchmark
    tests, and seed 8's parted there once too (another CI run), while alone and with the rest of
    this file it ran 95 every time (4 runs). That was against the environment's arm; NodeArm
    takes its IK differences out of the reference; a parting that comes only under load points
    to timing, which it cannot take out. (Seeds 2 and 8: with the default learner, coaching does
    that in 8 of 20 seeds in-process and raises success over all 20, docs/RESULTS.md "Coaching
    over topics"; in seed 8 it converges strictly sooner, in seed 2 both at once. Of those 8
    they have the fewest constraint retries (79 and 50 in the two runs) and short trials, which
    keeps them clear of timing: seed 12, with a 581-step free trial of 33 retries, parted from
    the in-process run over DDS in 1 of 3 runs on a quiet machine (167 retries), and seed 1
    learning alone parted at its sixth trial against the environment's arm.)"""
    graph.fast_simulation()
    alone = _learn(graph, tmp_path / "alone.npz", 6, seed=seed)
    # the coach's first answer for a new target (its IK) takes 100 ms of wall time, and on a
    # loaded machine several times that: a wide answer window (3 s of wall time at 5x) keeps
    # every coached step coached, as in-process, where the coach answers at once
    coached = _learn(graph, tmp_path / "coached.npz", 11, seed=seed, mode="coached",
                     **{"coaching.trials": 5, "coaching.coach_timeout_s": 15.0})
    config = LearnerNodeConfig(seed=seed, autosave=False, load_on_start=False)
    five = dataclasses.replace(config.coaching, trials=5)
    _, alone_in_process = drive_in_process(config, NodeArm(), np.array(TARGET), 6)
    _, coached_in_process = drive_in_process(
        dataclasses.replace(config, mode="coached", coaching=five), NodeArm(),
        np.array(TARGET), 11, coach=CoachLoop(CoachNodeConfig()))
    print(f"seed {seed}: over topics alone {_outline(alone)}, coached {_outline(coached)}; "
          f"in-process {_outline(alone_in_process)}, {_outline(coached_in_process)}")
    assert _outline(alone) == _outline(alone_in_process)
    assert _outline(coached)[:5] == _outline(coached_in_process)[:5]
    assert [r["phase"] for r in coached] == ["coached"] * 5 + ["learn"] * 6, coached
    assert all(r["reached"] for r in coached[:5]), coached  # the coach leads to the target
    free = coached[5:]
    converged = convergence_trial([r["reached"] for r in free])
    without = convergence_trial([r["reached"] for r in alone])
    shown = ([(r["steps"], r["reached"]) for r in free],
             [(r["steps"], r["reached"]) for r in alone])
    assert converged <= 3, shown
    assert converged < without or (converged == without == 1), shown
    assert sum(r["steps"] for r in free[:3]) < sum(r["steps"] for r in alone[:3]), shown


def _outline(rows: list) -> list[tuple]:
    """(steps, reached, retries) of each trial, from JSON rows or TrialResults."""
    return [(r["steps"], r["reached"], r["retries"]) if isinstance(r, dict)
            else (r.steps, r.reached, r.retries) for r in rows]


def test_the_learner_reports_a_missing_coach_and_learns_alone(graph: RosGraph,
                                                              tmp_path: Path) -> None:
    """No coach: the coached learner says so and learns alone; once a coach runs, trials
    are coached; after coaching.trials of them mode is learn again (the parameter too)."""
    probe = graph.probe
    graph.fast_simulation()  # the arm at its URDF velocity limits, in sim time
    graph.start("arm_sim")
    graph.start("kinematics")
    inbox = probe.subscribe(String, "learner/trial_result")
    learner = graph.start("learner", params={"weights_dir": str(tmp_path),
                                             "weights_file": "w.npz",
                                             "mode": "coached", "coaching.trials": 2})
    pub = probe.publisher(PoseStamped, "target_pose")
    assert probe.wait_for_subscribers(pub, timeout=20.0)
    pub.publish(target_pose())
    assert learner.wait_for_log("no node publishes coach_command", timeout=20.0), learner.log()
    assert probe.spin_until(lambda: len(inbox) >= 1, timeout=60.0), learner.log()
    assert _trials(inbox)[0]["phase"] == "learn"
    graph.start("coach")
    assert learner.wait_for_log("coach_command has 1 publisher", timeout=20.0), learner.log()
    pub_count = probe.publisher(PoseStamped, "target_pose")
    assert probe.wait_for_subscribers(pub_count, timeout=20.0, count=2)
    pub_count.publish(target_pose())  # the coach learns the target too
    assert probe.spin_until(
        lambda: [r["phase"] for r in _trials(inbox)].count("coached") >= 2, timeout=120.0), (
        _trials(inbox), learner.log()[-3000:])
    assert probe.spin_until(
        lambda: probe.get_parameters("learner", ["mode"])["mode"] == "learn", timeout=10.0)
    assert learner.wait_for_log("leaving coached mode", timeout=10.0)

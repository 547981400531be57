"""The graph a real robot runs: robot_description over DDS, and several robots on one domain
under their own namespaces, each with the params files of config/ unchanged."""

from __future__ import annotations

import json
import math

import pytest
import rosgraph
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph import RosGraph
from std_msgs.msg import String

from reach_rl_ros.robot.urdf import urdf_text

pytestmark = pytest.mark.ros

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""What RViz's RobotModel and robot_state_publisher's own users subscribe robot_description
with."""
TARGETS = {"/robot1": (0.62, -0.3, 1.4), "/robot2": (0.6, -0.2, 1.2)}
"""One reachable target each (the second 0.51 m from the shoulder, within the 0.68 m reach)."""
ABSOLUTE = {"/diagnostics", "/clock", "/rosout", "/parameter_events"}
"""The graph's absolute topics: /diagnostics and /clock (one sim time for all) by design, the
other two every node has."""


def test_robot_description_reaches_a_late_subscriber(graph: RosGraph) -> None:
    """The kinematics node publishes the URDF it runs with once, latched: a subscriber that
    comes seconds later (RViz, robot_state_publisher's tools) still gets it."""
    kinematics = graph.start("kinematics")
    assert kinematics.wait_for_log("arm right_shoulder_1_joint", timeout=30.0), \
        kinematics.describe()
    assert graph.probe.wait_for_publishers("robot_description", timeout=20.0)
    graph.probe.spin_for(1.0)  # published long before anyone listens
    late = graph.probe.subscribe(String, "robot_description", LATCHED)
    assert graph.probe.spin_until(lambda: late.messages, timeout=10.0), kinematics.describe()
    graph.probe.spin_for(0.5)
    assert len(late) == 1  # once, not on a timer
    assert late.last.data == urdf_text("", "")  # the packaged ARMAR-III model
    assert '<robot name="' in late.last.data
    info = graph.probe.node.get_publishers_info_by_topic("/robot_description")
    assert len(info) == 1 and info[0].qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert info[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE  # depth: not on DDS


def test_robot_description_can_be_left_to_robot_state_publisher(graph: RosGraph) -> None:
    """publish_robot_description:=false (the launch file's setting): no second publisher."""
    kinematics = graph.start("kinematics", params={"publish_robot_description": False})
    assert graph.probe.wait_for_publishers("hand_pose", timeout=30.0), kinematics.describe()
    graph.probe.spin_for(1.0)
    assert graph.probe.node.count_publishers("robot_description") == 0


def _position(key: str) -> list[float]:
    """A trial result's target ("target@x,y,z", rounded to the target resolution)."""
    assert key.startswith("target@"), key
    return [float(v) for v in key.removeprefix("target@").split(",")]


def test_two_robots_on_one_domain_do_not_hear_each_other(graph: RosGraph) -> None:
    """Two complete graphs (arm_sim, kinematics, learner) under /robot1 and /robot2 on one
    domain, every node with its config/<node>.yaml (keyed /**) and ``-r __ns:=``: each learner
    completes trials for its own target only, and saves its weights in its own default folder
    (derived from its fully qualified name). In fast simulation with one clock for both, as
    one simulator would give it: /robot1's arm_sim publishes /clock, /robot2's follows it."""
    probe = graph.probe
    graph.fast_simulation()
    inboxes = {}
    for ns in TARGETS:
        graph.start("arm_sim", namespace=ns, params={"publish_clock": ns == "/robot1"})
        graph.start("kinematics", namespace=ns)
        graph.start("learner", namespace=ns, params={"max_trials": 2})
        inboxes[ns] = probe.subscribe(String, f"{ns}/learner/trial_result")
    diagnostics = probe.subscribe(DiagnosticArray, "/diagnostics")
    descriptions = {ns: probe.subscribe(String, f"{ns}/robot_description", LATCHED)
                    for ns in TARGETS}
    for ns, position in TARGETS.items():
        pub = probe.publisher(PoseStamped, f"{ns}/target_pose")
        assert probe.wait_for_subscribers(pub, timeout=30.0), f"{ns}/learner does not listen"
        assert pub.get_subscription_count() == 1  # its own learner, not the other's
        pub.publish(rosgraph.target_pose(position))
    assert probe.spin_until(lambda: all(len(i) >= 2 for i in inboxes.values()), 240.0), \
        "\n".join(n.describe() for n in graph.nodes)
    for ns, inbox in inboxes.items():
        results = [json.loads(m.data) for m in inbox.messages]
        assert [r["trial"] for r in results] == [1, 2], results  # no trials of the other graph
        for result in results:
            assert math.dist(_position(result["target"]), TARGETS[ns]) < 0.05, (ns, result)
    other = {"/robot1": "/robot2", "/robot2": "/robot1"}
    for ns in TARGETS:
        assert probe.spin_until(lambda ns=ns: descriptions[ns].messages, timeout=10.0)
        assert len(descriptions[ns]) == 1  # its own kinematics node's, once
        weights = graph.log_dir / "ros_home" / "reach_rl_ros" / ns.strip("/") / "learner"
        assert (weights / "reach_rl_weights.npz").is_file(), sorted(graph.log_dir.rglob("*"))
        assert other[ns] not in str(weights)
    assert not (graph.log_dir / "ros_home" / "reach_rl_ros" / "learner").exists()
    topics = {name for name, _ in probe.node.get_topic_names_and_types()}
    strays = {t for t in topics - ABSOLUTE if not t.startswith(("/robot1/", "/robot2/"))}
    assert not strays, strays  # every topic of the package is relative
    for ns in TARGETS:
        for topic in ("joint_states", "hand_pose", "arm_parameter_states",
                      "arm_parameter_command", "forward_position_controller/commands",
                      "learner/trial_result"):
            assert f"{ns}/{topic}" in topics, (ns, topic, sorted(topics))
    assert probe.spin_until(lambda: {s.name for m in diagnostics.messages for s in m.status}
                            >= {f"reach_rl_ros: {ns}/{node}" for ns in TARGETS
                                for node in ("arm_sim", "kinematics", "learner")}, 10.0)
    nodes = set(probe.node.get_node_names_and_namespaces())
    for ns in TARGETS:
        assert {("arm_sim", ns), ("kinematics", ns), ("learner", ns)} <= nodes, nodes

"""The kinematics node in its own process (alone, and driving arm_sim)."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rosgraph import Inbox, Probe, RosGraph
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from reach_rl_ros.config import armar3_joint_names
from reach_rl_ros.robot.armar3_urdf import build_urdf
from reach_rl_ros.robot.joint_motion import parse_urdf_joints
from reach_rl_ros.robot.kinematics import ArmKinematics
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES

pytestmark = pytest.mark.ros

RIGHT = list(armar3_joint_names("right"))
LEFT = list(armar3_joint_names("left"))
COMMANDS = "forward_position_controller/commands"
REFERENCE = np.radians([60.0, 75.0, 90.0, 30.0])
POSTURE = np.radians([10.0, 20.0, -10.0, -30.0, 0.0, 0.0, 0.0])
OTHER = np.radians([-20.0, 40.0, 15.0, -60.0, 0.0, 0.0, 0.0])
UNREACHABLE = np.radians([170.0, 0.0, 10.0, 0.0])
TENTH_DEGREE = math.radians(0.1)


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(build_urdf())



def joint_state(right: np.ndarray, sec: int = 7) -> JointState:
    """All 14 joints, the left arm first (the node must look joints up by name)."""
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 250
    msg.name = [*LEFT, *RIGHT]
    msg.position = [0.0] * 7 + [float(v) for v in right]
    return msg


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def wait_new(probe: Probe, inbox: Inbox, count: int, timeout: float = 2.0) -> bool:
    return probe.spin_until(lambda: len(inbox) > count, timeout)


def wait_stream_done(probe: Probe, inbox: Inbox, quiet: float = 0.3,
                     timeout: float = 10.0) -> bool:
    """Wait until a stream of commands has begun and then paused for ``quiet`` s (the IK
    result is reached: the node sends it in steps within the velocity limits)."""
    deadline = time.monotonic() + timeout
    seen, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        if len(inbox) != seen:
            seen, since = len(inbox), time.monotonic()
        elif seen > 0 and time.monotonic() - since >= quiet:
            return True
        probe.spin_for(0.02)
    return False


def assert_within_velocity_limits(inbox: Inbox, kin: ArmKinematics) -> None:
    """No step between consecutive commands is larger than a joint's URDF velocity limit over
    two command periods (the most one step may use: node_logic.command_stream)."""
    velocity = {j.name: j.velocity for j in parse_urdf_joints(build_urdf())}
    limits = np.array([velocity[n] for n in kin.joint_names])
    data = [np.array(m.data) for m in inbox.messages]
    steps = [np.abs(b - a) for a, b in itertools.pairwise(data)]
    assert all(np.all(step <= limits * 0.02 + 1e-9) for step in steps), max(
        float(np.max(step)) for step in steps)


def test_forward_inverse_and_bad_input(graph: RosGraph, kin: ArmKinematics) -> None:
    node = graph.start("kinematics")
    probe = graph.probe
    params = probe.subscribe(JointState, "arm_parameter_states")
    poses = probe.subscribe(PoseStamped, "hand_pose")
    commands = probe.subscribe(Float64MultiArray, COMMANDS)
    joints_pub = probe.publisher(JointState, "joint_states")
    command_pub = probe.publisher(Float64MultiArray, "arm_parameter_command")
    assert probe.wait_for_subscribers(joints_pub, 15.0), node.describe()
    assert probe.wait_for_subscribers(command_pub)
    assert probe.wait_for_publishers("arm_parameter_states")

    # Before any joint state, commands are refused.
    command_pub.publish(Float64MultiArray(data=kin.parameters(OTHER).tolist()))
    assert node.wait_for_log("no joint_states received yet")
    probe.spin_for(0.2)
    assert len(commands) == 0

    # Forward: arm parameters and hand pose of the posture, with the joint state's stamp.
    joints_pub.publish(joint_state(POSTURE))
    assert wait_new(probe, params, 0) and wait_new(probe, poses, 0)
    state = kin.forward(POSTURE, reference=REFERENCE)
    msg = params.last
    assert list(msg.name) == list(PARAMETER_NAMES)
    assert np.allclose(msg.position, state.parameters, rtol=0.0, atol=1e-9)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 250)
    pose = poses.last
    assert pose.header.frame_id == "base_link" and pose.header.stamp.sec == 7
    p, o = pose.pose.position, pose.pose.orientation
    assert np.allclose([p.x, p.y, p.z], state.tcp_position, rtol=0.0, atol=1e-9)
    assert math.isclose(o.x**2 + o.y**2 + o.z**2 + o.w**2, 1.0, abs_tol=1e-12)
    assert np.allclose(quaternion_matrix(o.x, o.y, o.z, o.w), state.tcp_rotation, atol=1e-9)

    # Inverse: a reachable posture becomes a joint command inside the limits.
    target = kin.parameters(OTHER)
    command_pub.publish(Float64MultiArray(data=target.tolist()))
    assert wait_new(probe, commands, 0), node.describe()
    assert wait_stream_done(probe, commands), node.describe()
    assert_within_velocity_limits(commands, kin)
    assert len(commands) > 5  # in steps, not one jump
    q = np.array(commands.last.data)
    assert q.shape == (7,)
    assert np.all(q >= kin.lower) and np.all(q <= kin.upper)
    assert np.allclose(q[4:], 0.0)  # held forearm roll and wrist
    reached = kin.forward(q, reference=REFERENCE).parameters
    assert np.abs(reached - kin.forward(OTHER, reference=REFERENCE).parameters).max() \
        < TENTH_DEGREE

    # Unreachable: no joint command, and the current parameters again at once.
    count, sent = len(params), len(commands)
    command_pub.publish(Float64MultiArray(data=UNREACHABLE.tolist()))
    assert wait_new(probe, params, count), node.describe()
    assert np.allclose(params.last.position, state.parameters, atol=1e-9)
    assert params.last.header.stamp.sec == 7
    probe.spin_for(0.3)
    assert len(commands) == sent
    assert node.wait_for_log("not commanded: unreachable within the joint limits")

    # Bad joint states and commands are dropped; the node stays up.
    count = len(params)
    missing = joint_state(OTHER)
    del missing.name[-1]
    del missing.position[-1]
    with_nan = joint_state(OTHER)
    with_nan.position[9] = math.nan
    mismatched = joint_state(OTHER)
    mismatched.position = mismatched.position[:10]
    for bad in (missing, with_nan, mismatched):
        joints_pub.publish(bad)
    command_pub.publish(Float64MultiArray(data=[0.1, 0.2, 0.3]))
    command_pub.publish(Float64MultiArray(data=[0.1, math.nan, 0.3, 0.4]))
    probe.spin_for(0.3)
    assert len(params) == count and len(commands) == sent
    assert node.wait_for_log("dropped joint_states")
    assert node.wait_for_log("dropped arm_parameter_command")
    joints_pub.publish(joint_state(OTHER, sec=8))
    assert wait_new(probe, params, count)
    assert params.last.header.stamp.sec == 8
    assert node.running

    # Parameters at run time: refused with the model's reason, or taking effect.
    (held,) = probe.set_parameters("kinematics", {"held_joints_deg": [0.0, 90.0, 0.0]})
    assert not held.successful and "held joint values outside the limits" in held.reason
    (axis,) = probe.set_parameters("kinematics", {"lateral_axis": [1.0, 1.0, 0.0]})
    assert not axis.successful and "unit vector" in axis.reason
    (frame,) = probe.set_parameters("kinematics", {"tcp_frame": "nowhere"})
    assert not frame.successful and "nowhere" in frame.reason
    (joints,) = probe.set_parameters("kinematics", {"joints": RIGHT[::-1]})
    assert not joints.successful and "read-only" in joints.reason
    (ref,) = probe.set_parameters("kinematics", {"yaw_reference_deg": [60.0, 435.0, 90.0, 30.0]})
    assert ref.successful, ref.reason
    count = len(params)
    joints_pub.publish(joint_state(OTHER, sec=9))
    assert wait_new(probe, params, count)
    shifted = kin.forward(OTHER, reference=REFERENCE).parameters
    assert math.isclose(params.last.position[1], shifted[1] + 2 * math.pi, abs_tol=1e-9)


def test_kinematics_drives_arm_sim(graph: RosGraph, kin: ArmKinematics) -> None:
    graph.fast_simulation()  # the arm moves at its URDF limits, in sim time
    sim = graph.start("arm_sim")
    node = graph.start("kinematics")
    probe = graph.probe
    params = probe.subscribe(JointState, "arm_parameter_states")
    reached = probe.subscribe(Float64MultiArray, "arm_parameter_command_reached")
    command_pub = probe.publisher(Float64MultiArray, "arm_parameter_command")
    assert probe.spin_until(lambda: len(params) > 0, 15.0), node.describe() + sim.describe()
    assert np.allclose(params.last.position, kin.forward(np.zeros(7), REFERENCE).parameters,
                       atol=1e-9)
    assert probe.wait_for_subscribers(command_pub)
    target = kin.forward(OTHER, reference=REFERENCE).parameters
    command_pub.publish(Float64MultiArray(data=target.tolist()))
    assert probe.spin_until(lambda: len(reached) > 0, 10.0), node.describe() + sim.describe()
    # the echo is the command itself, and comes only once the arm is at its goal
    assert list(reached.last.data) == target.tolist()
    assert np.abs(np.array(params.last.position) - target).max() < TENTH_DEGREE
    assert probe.spin_until(
        lambda: np.abs(np.array(params.last.position) - target).max() < 1e-6, 3.0), \
        node.describe() + sim.describe()
    probe.spin_for(0.3)
    assert len(reached) == 1  # once per command


def test_the_joint_trajectory_interface_times_each_goal_by_the_limits(
        graph: RosGraph, kin: ArmKinematics) -> None:
    """command_interface joint_trajectory: one JointTrajectory per IK result, one point at the
    goal with zero velocities and time_from_start = the slowest joint at its URDF limit ×
    velocity_scale from the measured posture; nothing on the position controller."""
    node = graph.start("kinematics", params={"command_interface": "joint_trajectory",
                                             "velocity_scale": 0.5})
    probe = graph.probe
    trajectories = probe.subscribe(JointTrajectory, "joint_trajectory_controller/joint_trajectory")
    commands = probe.subscribe(Float64MultiArray, COMMANDS)
    reached = probe.subscribe(Float64MultiArray, "arm_parameter_command_reached")
    joints_pub = probe.publisher(JointState, "joint_states")
    command_pub = probe.publisher(Float64MultiArray, "arm_parameter_command")
    assert probe.wait_for_subscribers(joints_pub, 15.0), node.describe()
    assert probe.wait_for_subscribers(command_pub)
    joints_pub.publish(joint_state(POSTURE))
    assert probe.wait_for_publishers("arm_parameter_states")
    probe.spin_for(0.3)
    target = kin.parameters(OTHER)
    command_pub.publish(Float64MultiArray(data=target.tolist()))
    assert wait_new(probe, trajectories, 0, timeout=5.0), node.describe()
    msg = trajectories.last
    assert list(msg.joint_names) == list(kin.joint_names) and len(msg.points) == 1
    point = msg.points[0]
    goal = np.array(point.positions)
    assert np.all(goal >= kin.lower) and np.all(goal <= kin.upper)
    assert np.allclose(kin.forward(goal, reference=REFERENCE).parameters, target, atol=1e-6)
    assert list(point.velocities) == [0.0] * 7
    velocity = {j.name: j.velocity for j in parse_urdf_joints(build_urdf())}
    speeds = 0.5 * np.array([velocity[n] for n in kin.joint_names])
    expected = float(np.max(np.abs(goal - POSTURE) / speeds))
    seconds = point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec
    assert expected > 0.05 and seconds == pytest.approx(expected, abs=1e-8)
    assert len(commands) == 0  # no position stream beside the trajectory
    assert len(reached) == 0  # the arm has not moved yet
    joints_pub.publish(joint_state(goal, sec=8))  # the controller got it there
    assert wait_new(probe, reached, 0), node.describe()
    assert list(reached.last.data) == target.tolist()

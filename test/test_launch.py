"""launch/reach.launch.py evaluated by the real ``launch`` and ``launch_ros`` (launch_check.py):
on a ROS 2 install they are importable; elsewhere set REACH_RL_ROS_LAUNCH_PATH to a folder
holding their Python packages (e.g. from the ros2/launch and ros2/launch_ros sources). Skipped
when neither is there; test_packaging.py checks the file statically in any case."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXTRA = os.environ.get("REACH_RL_ROS_LAUNCH_PATH", "")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    path = [p for p in (EXTRA, str(ROOT), env.get("PYTHONPATH", "")) if p]
    env["PYTHONPATH"] = os.pathsep.join(path)
    return env


def _launch_available() -> bool:
    probe = subprocess.run([sys.executable, "-c", "import launch, launch_ros.actions"],
                           env=_env(), capture_output=True, check=False, timeout=60)
    return probe.returncode == 0


pytestmark = pytest.mark.skipif(not _launch_available(),
                                reason="launch/launch_ros not importable "
                                       "(set REACH_RL_ROS_LAUNCH_PATH)")


def evaluate(*arguments: str) -> tuple[dict[str, str], dict[str, dict]]:
    """(declared argument → default, node name → what the launch would start)."""
    result = subprocess.run([sys.executable, str(ROOT / "test" / "launch_check.py"),
                             *arguments], env=_env(), capture_output=True, text=True,
                            check=False, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    items = json.loads(result.stdout)
    declared = {i["argument"]: i["default"] for i in items if "argument" in i}
    nodes = {i["name"]: i for i in items if "package" in i}
    return declared, nodes


def values(node: dict) -> dict:
    merged: dict = {}
    for param in node["parameters"]:
        for section in param.get("values", {}).values():
            merged.update(section["ros__parameters"])
    return merged


def test_the_default_launch() -> None:
    declared, nodes = evaluate()
    assert declared == {"use_sim": "true", "use_coach": "false", "learner_mode": "learn",
                        "use_rviz": "false", "namespace": "", "use_sim_time": "false",
                        "joint_states_topic": "joint_states"}
    assert set(nodes) == {"/arm_sim", "/kinematics", "/learner", "/robot_state_publisher"}
    for name in ("arm_sim", "kinematics", "learner"):
        node = nodes[f"/{name}"]
        assert node["package"] == "reach_rl_ros" and node["executable"] == name
        assert {"file": f"share/reach_rl_ros/config/{name}.yaml"} in node["parameters"]
        assert values(node)["use_sim_time"] is False
    assert values(nodes["/kinematics"])["publish_robot_description"] is False
    assert values(nodes["/learner"])["mode"] == "learn"
    rsp = nodes["/robot_state_publisher"]
    assert rsp["package"] == rsp["executable"] == "robot_state_publisher"
    urdf = (ROOT / "urdf" / "armar3.urdf").read_text()
    assert values(rsp)["robot_description"] == urdf
    assert ["joint_states", "joint_states"] in rsp["remappings"]


def test_rviz_namespace_and_sim_time() -> None:
    _, nodes = evaluate("use_rviz:=true", "namespace:=robot1", "use_sim_time:=true",
                        "use_coach:=true", "joint_states_topic:=/arm/joint_states")
    names = {"arm_sim", "kinematics", "learner", "coach", "robot_state_publisher", "rviz2"}
    assert set(nodes) == {f"/robot1/{n}" for n in names}
    for node in nodes.values():
        assert node["namespace"] == "/robot1"
        assert values(node)["use_sim_time"] is True
    rviz = nodes["/robot1/rviz2"]
    assert rviz["package"] == rviz["executable"] == "rviz2"
    assert rviz["arguments"] == ["-d", "<prefix>/share/reach_rl_ros/rviz/reach.rviz"]
    for name in ("arm_sim", "kinematics", "robot_state_publisher"):
        assert nodes[f"/robot1/{name}"]["remappings"] == [["joint_states", "/arm/joint_states"]]


def test_a_real_arm() -> None:
    _, nodes = evaluate("use_sim:=false", "learner_mode:=exploit")
    assert "/arm_sim" not in nodes and "/kinematics" in nodes
    assert values(nodes["/learner"])["mode"] == "exploit"

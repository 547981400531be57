"""node_logic.inputs (the bounds on message values) and nodes.parameters'
warn_unknown_parameters (params-file keys and sections no node uses), without a ROS graph."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from reach_rl_ros.config.nodes import NODE_CONFIGS, LearnerNodeConfig
from reach_rl_ros.config.ros_parameters import parameter_specs
from reach_rl_ros.node_logic import inputs
from reach_rl_ros.node_logic.inputs import InputError
from reach_rl_ros.nodes.parameters import params_files, warn_unknown_parameters


@pytest.mark.parametrize(("xyz", "cause", "text"), [
    ((1e308, 0.0, 0.0), "target_pose.position.workspace",
     "lies 1e+308 m from the base origin, beyond workspace_radius_m = 3 m"),
    ((1e155, 1e155, 0.0), "target_pose.position.workspace", "1.414e+155 m"),
    ((0.3, math.nan, 1.4), "target_pose.position", "not finite"),
    ((0.3, 1.4), "target_pose.position", "must be 3 numbers, got 2 values"),
    ("abc", "target_pose.position", "must be 3 numbers"),
])
def test_positions_are_bounded_by_the_workspace(xyz: object, cause: str, text: str) -> None:
    with pytest.raises(InputError, match=text.replace("+", r"\+")) as caught:
        inputs.position("target_pose", xyz, 3.0)
    assert caught.value.cause == cause
    np.testing.assert_array_equal(inputs.position("target_pose", (0.3, 0.6, 1.4), 3.0),
                                  [0.3, 0.6, 1.4])


def test_angles_coach_steps_and_stamps_have_bounds() -> None:
    with pytest.raises(InputError, match="upper_arm_yaw = 1e\\+155") as caught:
        inputs.angles("arm_parameter_states", [0.0, 1e155, 0.0, 0.0])
    assert caught.value.cause == "arm_parameter_states.position.range"
    bounds = LearnerNodeConfig().bounds()
    small = np.radians([1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(inputs.coach_step(small, bounds.step_to_units, 250.0), small)
    with pytest.raises(InputError, match="beyond 4 × step length = 1000 units"):
        inputs.coach_step(np.radians([90.0, 0, 0, 0]), bounds.step_to_units, 250.0)
    assert inputs.stamp("hand_pose", (5, 0), 0.0) == (5, 0)  # stale and near ones pass
    for bad in ((-1, 0), (0, 10**9), (2**31, 0), (120, 0), ("x", 0)):
        with pytest.raises(InputError, match="stamp"):
            inputs.stamp("hand_pose", bad, 0.0)
    assert inputs.beyond_reach(np.array([0.0, 0.0, 2.0]), (0.0, 0.0, 0.0), 0.5) == 1.5


class FakeNode:
    def __init__(self, name: str = "learner", namespace: str = "") -> None:
        self.name, self.fqn = name, f"{namespace}/{name}"
        self.lines: list[str] = []

    def get_name(self) -> str:
        return self.name

    def get_fully_qualified_name(self) -> str:
        return self.fqn

    def has_parameter(self, name: str) -> bool:
        return False

    def get_logger(self) -> FakeNode:
        return self

    def warning(self, text: str) -> None:
        self.lines.append(text)


SPECS = parameter_specs(LearnerNodeConfig())


def test_params_files_are_found_among_the_ros_arguments() -> None:
    argv = ["learner", "--params-file", "not_ros.yaml", "--ros-args", "-p", "a:=1",
            "--params-file", "one.yaml", "--params-file=two.yaml", "--", "--params-file", "x"]
    assert params_files(argv) == ["one.yaml", "two.yaml"]


def test_unknown_keys_and_sections_are_named_with_the_nearest(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "learner:\n  ros__parameters:\n    lerning.learning_rate: 0.5\n    mode: learn\n"
        "    use_sim_time: false\n    kernels:\n      count: 5\n      cuont: 6\n"
        "/**:\n  ros__parameters:\n    rate_hz: 50.0\n    colour: red\n"
        "lerner:\n  ros__parameters:\n    seed: 1\n"
        "kinematcs:\n  ros__parameters:\n    seed: 1\n"
        "robot_state_publisher:\n  ros__parameters:\n    x: 1\n"
        "/other_ns/learner:\n  ros__parameters:\n    nonsense: 1\n")
    node = FakeNode()
    found = warn_unknown_parameters(node, SPECS, ["--ros-args", "--params-file", str(path)])
    assert found == node.lines
    text = "\n".join(found)
    assert "'lerning.learning_rate' in section '/learner'" in text
    assert "did you mean 'learning.learning_rate'?" in text
    assert "'kernels.cuont'" in text and "did you mean 'kernels.count'?" in text
    assert "'colour' in section '/**'" in text  # rate_hz is arm_sim's: not reported
    assert "rate_hz" not in text and "use_sim_time" not in text and "nonsense" not in text
    assert "section '/lerner' is for no node" in text and "did you mean 'learner'?" in text
    assert "kinematcs" not in text  # nearest to kinematics: that node reports it
    assert "section '/robot_state_publisher'" in text  # near no node: everyone reports it
    assert len(found) == 5, found
    kinematics = FakeNode("kinematics")
    assert any("'/kinematcs'" in line for line in warn_unknown_parameters(
        kinematics, (), ["--ros-args", "--params-file", str(path)]))


def test_a_clean_or_missing_params_file(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[1]
    node = FakeNode()
    args = ["--ros-args", "--params-file", str(root / "config" / "learner.yaml")]
    assert warn_unknown_parameters(node, SPECS, args) == []
    missing = warn_unknown_parameters(node, SPECS, ["--ros-args", "--params-file",
                                                    str(tmp_path / "none.yaml")])
    assert len(missing) == 1 and "cannot read it" in missing[0]
    namespaced = FakeNode(namespace="/left")
    args = ["--ros-args", "--params-file", str(root / "config" / "learner.yaml")]
    assert warn_unknown_parameters(namespaced, SPECS, args) == []  # /** applies, and is clean


@pytest.mark.parametrize("name", sorted(NODE_CONFIGS))
def test_the_wildcard_params_files_are_checked_as_the_nodes_own(tmp_path: Path,
                                                                 name: str) -> None:
    """config/<node>.yaml is keyed /** (any namespace, any node name): clean for its node under
    a namespace, and a key of another node slipped into it is still reported (the file is that
    node's own, not one shared by several nodes)."""
    root = Path(__file__).resolve().parents[1]
    specs = parameter_specs(NODE_CONFIGS[name]())
    committed = root / "config" / f"{name}.yaml"
    assert yaml.safe_load(committed.read_text()).keys() == {"/**"}
    for namespace in ("", "/robot1", "/a/b"):
        node = FakeNode(name, namespace)
        assert warn_unknown_parameters(node, specs,
                                       ["--ros-args", "--params-file", str(committed)]) == []
    foreign = "rate_hz" if name != "arm_sim" else "mode"  # arm_sim's / the learner's
    typo = tmp_path / f"{name}.yaml"
    typo.write_text(committed.read_text() + f"    {foreign}: 1\n    use_sim_time: true\n")
    node = FakeNode(name, "/robot2")
    found = warn_unknown_parameters(node, specs, ["--ros-args", "--params-file", str(typo)])
    assert len(found) == 1 and f"'{foreign}' in section '/**'" in found[0], found
    assert f"no parameter of /robot2/{name}" in found[0]

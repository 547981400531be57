"""Node configs, their parameter specs, and the params files in config/ (no ROS needed)."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.config.components import (
    ActionConfig,
    ArmKinematicsConfig,
    ConfigError,
    ExperimentConfig,
    RewardConfig,
)
from reach_rl_ros.config.nodes import (
    NODE_CONFIGS,
    ArmSimConfig,
    KinematicsNodeConfig,
    _yaml_scalar,
    apply_values,
    field_docs,
    main,
    parameter_specs,
    params_yaml,
    urdf_text,
)
from reach_rl_ros.robot.armar3_urdf import build_urdf

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"rate_hz": 0.0}, "arm_sim.rate_hz"),
    ({"rate_hz": math.nan}, "arm_sim.rate_hz"),
    ({"max_joint_speed": -1.0}, "arm_sim.max_joint_speed"),
    ({"joints": ()}, "arm_sim.joints"),
    ({"joints": ("a", "a")}, "arm_sim.joints"),
    ({"joints": "abc"}, "arm_sim.joints"),
    ({"publish_on_command": 1}, "arm_sim.publish_on_command"),
    ({"initial_positions_deg": (0.0, math.nan)}, "arm_sim.initial_positions_deg[1]"),
    ({"initial_positions_deg": "0"}, "arm_sim.initial_positions_deg"),
    ({"urdf_path": 3}, "arm_sim.urdf_path"),
    ({"robot_description": None}, "arm_sim.robot_description"),
])
def test_arm_sim_config_errors_name_the_field(kwargs: dict[str, Any], needle: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(needle)):
        ArmSimConfig(**kwargs)


@pytest.mark.parametrize(("values", "needle"), [
    ({"yaw_reference_deg": [1.0, 2.0, 3.0]}, "kinematics.yaw_reference_deg"),
    ({"ik_damping": -1.0}, "kinematics.ik_damping"),
    ({"lateral_axis": [1.0, 1.0, 0.0]}, "kinematics.lateral_axis"),
    ({"joints": ["a"] * 7}, "kinematics.joints"),
    ({"reach_tolerance_m": 1e-12}, "kinematics.reach_tolerance_m"),
    ({"ik_max_iterations": 0}, "kinematics.ik_max_iterations"),
    ({"base_frame": ""}, "kinematics.base_frame"),
    ({"rate": 1.0}, "unknown parameter 'rate'"),
    ({"ik_damping": "x"}, "ik_damping must be a float"),
])
def test_kinematics_parameter_errors_name_the_field(values: dict[str, Any], needle: str) -> None:
    cfg = KinematicsNodeConfig()
    with pytest.raises(ConfigError, match=re.escape(needle)):
        apply_values(cfg, parameter_specs(cfg), values)


def test_defaults_are_valid_and_as_documented() -> None:
    sim = ArmSimConfig()
    assert sim.joints == tuple(f"right_{p}_joint" for p in (
        "shoulder_1", "shoulder_2", "upperarm", "elbow", "underarm", "wrist_1", "wrist_2"))
    assert (sim.rate_hz, sim.max_joint_speed, sim.publish_on_command) == (100.0, 0.0, True)
    assert sim.initial_positions_deg == ()
    kin = KinematicsNodeConfig()
    assert kin.yaw_reference_deg == (60.0, 75.0, 90.0, 30.0)
    assert kin.arm == ArmKinematicsConfig()
    assert ArmSimConfig(initial_positions_deg=[1, 2]).initial_positions_deg == (1.0, 2.0)


def test_kinematics_parameters_are_the_arm_fields_one_to_one() -> None:
    specs = parameter_specs(KinematicsNodeConfig())
    arm_fields = [f.name for f in dataclasses.fields(ArmKinematicsConfig)]
    assert [s.name for s in specs] == ["urdf_path", "robot_description", "yaw_reference_deg",
                                       *arm_fields]
    assert all(s.path == ("arm", s.name) for s in specs[3:])
    kinds = {s.name: s.kind for s in specs}
    assert kinds["joints"] == "str_array" and kinds["lateral_axis"] == "float_array"
    assert kinds["ik_max_iterations"] == "int" and kinds["ik_damping"] == "float"
    assert {s.name for s in specs if s.read_only} == {"urdf_path", "robot_description", "joints"}
    assert all(s.description for s in specs), [s.name for s in specs if not s.description]
    cfg = apply_values(KinematicsNodeConfig(), specs, {"ik_damping": 0.01,
                                                       "held_joints_deg": [1.0, 2.0, 3.0]})
    assert cfg.arm.ik_damping == 0.01 and cfg.arm.held_joints_deg == (1.0, 2.0, 3.0)


def test_arm_sim_specs_carry_types_ranges_and_read_only() -> None:
    specs = {s.name: s for s in parameter_specs(ArmSimConfig())}
    assert list(specs) == [f.name for f in dataclasses.fields(ArmSimConfig)]
    assert specs["initial_positions_deg"].kind == "float_array"
    assert specs["initial_positions_deg"].default == []
    assert specs["rate_hz"].range == (1.0, 1000.0) and not specs["rate_hz"].read_only
    assert specs["max_joint_speed"].range == (0.0, 100.0)
    assert specs["joints"].read_only and specs["urdf_path"].read_only
    assert specs["publish_on_command"].kind == "bool"
    for spec in specs.values():  # a range never forbids what the config accepts
        if spec.range is not None:
            ArmSimConfig(**{spec.name: spec.range[0]})
            ArmSimConfig(**{spec.name: spec.range[1]})


def test_ros_values_become_config_values() -> None:
    cfg = ArmSimConfig()
    specs = parameter_specs(cfg)
    same = apply_values(cfg, specs, {s.name: s.default for s in specs})
    assert same == cfg
    new = apply_values(cfg, specs, {"initial_positions_deg": [1.0] * 14, "rate_hz": 50.0,
                                    "publish_on_command": False})
    assert new.initial_positions_deg == (1.0,) * 14 and new.rate_hz == 50.0
    assert not new.publish_on_command
    with pytest.raises(ConfigError, match="publish_on_command must be a bool"):
        apply_values(cfg, specs, {"publish_on_command": 1})


def test_nested_sections_get_dotted_names() -> None:
    cfg = ExperimentConfig()
    specs = {s.name: s for s in parameter_specs(cfg)}
    assert "env" in specs and "action.step_length" in specs and "reward.structure" in specs
    assert specs["action.step_length"].path == ("action", "step_length")
    assert specs["action.step_length"].description.startswith("Length of the normalised step")
    new = apply_values(cfg, list(specs.values()), {"action.step_length": 100.0,
                                                    "reward.structure": "A"})
    assert new.action.step_length == 100.0 and new.reward.structure == "A"
    assert new.kernels == cfg.kernels
    with pytest.raises(ConfigError, match=re.escape("action.step_length")):
        apply_values(cfg, list(specs.values()), {"action.step_length": -1.0})


def test_a_mapping_of_sections_works_too() -> None:
    sections = {"": ArmSimConfig(), "action": ActionConfig(), "reward": RewardConfig()}
    specs = parameter_specs(sections)
    names = [s.name for s in specs]
    assert "rate_hz" in names and "action.smoothing" in names and "reward.slope" in names
    new = apply_values(sections, specs, {"reward.slope": 0.5, "rate_hz": 10.0})
    assert new["reward"].slope == 0.5 and new[""].rate_hz == 10.0
    assert new["action"] is sections["action"]
    with pytest.raises(ConfigError, match=re.escape("reward.slope")):
        apply_values(sections, specs, {"reward.slope": -0.5})


def test_clashing_names_and_unmappable_fields_are_refused() -> None:
    with pytest.raises(TypeError, match="'rate_hz' is used by both"):
        parameter_specs(_clash())

    @dataclasses.dataclass(frozen=True)
    class Odd:
        value: dict = dataclasses.field(default_factory=dict)

    with pytest.raises(TypeError, match="cannot map"):
        parameter_specs(Odd())
    with pytest.raises(TypeError, match="dataclass"):
        parameter_specs({"x": 3})


def _clash() -> Any:
    @dataclasses.dataclass(frozen=True)
    class Flat:
        rate_hz: float = 1.0
        sim: ArmSimConfig = dataclasses.field(default_factory=ArmSimConfig,
                                              metadata={"parameter_prefix": ""})

    return Flat()


def test_field_docs_reads_attribute_docstrings() -> None:
    docs = field_docs(ActionConfig)
    assert docs["smoothing"] == "c of eq. 4: weight of the current step against the previous one."
    assert "noise_fraction" not in docs  # no docstring


@pytest.mark.parametrize("node", sorted(NODE_CONFIGS))
def test_committed_params_files_are_the_generated_defaults(node: str) -> None:
    committed = (ROOT / "config" / f"{node}.yaml").read_text()
    assert committed == params_yaml(node), \
        f"regenerate: python -m reach_rl_ros.config.nodes {node} > config/{node}.yaml"
    data = yaml.safe_load(committed)
    assert list(data) == [node] and list(data[node]) == ["ros__parameters"]
    values = data[node]["ros__parameters"]
    specs = parameter_specs(NODE_CONFIGS[node]())
    assert list(values) == [s.name for s in specs]
    for spec in specs:
        assert values[spec.name] == spec.default, spec.name
        if spec.kind == "float":
            assert isinstance(values[spec.name], float), spec.name  # 1.0, never 1
        if spec.kind == "float_array":
            assert all(isinstance(v, float) for v in values[spec.name]), spec.name
    assert all(len(line) <= 100 for line in committed.splitlines())


def test_params_yaml_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["arm_sim"]) == 0
    assert capsys.readouterr().out == params_yaml("arm_sim")
    with pytest.raises(ConfigError, match="unknown node 'nope'"):
        params_yaml("nope")


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_yaml_floats_read_back_as_the_same_float(value: float) -> None:
    text = _yaml_scalar(value)
    assert "." in text or "inf" in text
    back = yaml.safe_load(text)
    assert isinstance(back, float) and back == value


def test_urdf_text_prefers_robot_description(tmp_path: Path) -> None:
    assert urdf_text("", "<robot name='x'/>") == "<robot name='x'/>"
    assert urdf_text("/nonexistent.urdf", "<robot name='x'/>") == "<robot name='x'/>"
    path = tmp_path / "r.urdf"
    path.write_text("<robot name='y'/>")
    assert urdf_text(str(path), "  ") == "<robot name='y'/>"
    assert urdf_text("", "") == build_urdf()
    with pytest.raises(ConfigError, match="urdf_path"):
        urdf_text(str(tmp_path / "missing.urdf"), "")


def test_node_config_and_joint_motion_need_only_numpy() -> None:
    script = """
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):
    BLOCKED = ("rclpy", "pinocchio", "scipy", "matplotlib", "yaml", "rcl_interfaces")
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.BLOCKED:
            raise ImportError(f"blocked in this test: {name}")
        return None

sys.meta_path.insert(0, Block())
from reach_rl_ros.config import nodes as node_config
from reach_rl_ros.robot import joint_motion
text = node_config.urdf_text("", "")
motion = joint_motion.JointMotion(joint_motion.parse_urdf_joints(text), ["right_elbow_joint"])
assert motion.command([9.0])[0].joint == "right_elbow_joint"
assert "rate_hz: 100.0" in node_config.params_yaml("arm_sim")
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


@pytest.mark.parametrize("kwargs, needle", [
    ({"source": "oracle"}, "coach.source"),
    ({"step_length": 0.0}, "coach.step_length"),
    ({"republish_s": 0.0}, "coach.republish_s"),
    ({"low_deg": (0.0, 0.0, 0.0)}, "low_deg"),
    ({"shoulder_position": (0.0, math.nan, 1.0)}, "coach.shoulder_position[1]"),
    ({"lateral_axis": (1.0, 1.0, 0.0)}, "coach.lateral_axis"),
    ({"posture_scale": -1.0}, "coach.posture_scale"),
    ({"base_frame": ""}, "coach.base_frame"),
])
def test_coach_config_errors_name_the_field(kwargs: dict[str, Any], needle: str) -> None:
    from reach_rl_ros.config.nodes import CoachNodeConfig

    with pytest.raises(ConfigError, match=re.escape(needle)):
        CoachNodeConfig(**kwargs)


@pytest.mark.parametrize("kwargs, needle", [
    ({"variant": "shouting"}, "coaching.variant"),
    ({"trials": 0}, "learner.coaching.trials"),
    ({"discount": 1.0}, "coaching.discount"),
    ({"punish_units": "both"}, "coaching.punish_units"),
    ({"max_steps": 0}, "learner.coaching.max_steps"),
    ({"coach_timeout_s": 0.0}, "learner.coaching.coach_timeout_s"),
    ({"flip_at_release": 1}, "learner.coaching.flip_at_release"),
])
def test_learner_coaching_errors_name_the_field(kwargs: dict[str, Any], needle: str) -> None:
    from reach_rl_ros.config.nodes import LearnerCoachingConfig

    with pytest.raises(ConfigError, match=re.escape(needle)):
        LearnerCoachingConfig(**kwargs)

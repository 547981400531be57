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

from reach_rl_ros.config import ArmKinematicsConfig, ConfigError
from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.config.nodes import (
    ArmSimConfig,
    KinematicsNodeConfig,
    LearnerCoachingConfig,
    LearnerNodeConfig,
)
from reach_rl_ros.config.ros_parameters import apply_values, parameter_specs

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
    assert [s.name for s in specs] == ["urdf_path", "robot_description",
                                       "publish_robot_description", "yaw_reference_deg",
                                       "velocity_scale", "command_rate_hz",
                                       "command_interface", "arrival_tolerance_deg",
                                       *arm_fields]
    assert all(s.path == ("arm", s.name) for s in specs[8:])
    kinds = {s.name: s.kind for s in specs}
    assert kinds["joints"] == "str_array" and kinds["lateral_axis"] == "float_array"
    assert kinds["ik_max_iterations"] == "int" and kinds["ik_damping"] == "float"
    assert {s.name for s in specs if s.read_only} == {"urdf_path", "robot_description", "joints",
                                                      "publish_robot_description"}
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
            wrap = (lambda v: (v,)) if spec.kind.endswith("_array") else (lambda v: v)
            ArmSimConfig(**{spec.name: wrap(spec.range[0])})
            ArmSimConfig(**{spec.name: wrap(spec.range[1])})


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
from reach_rl_ros.config import params_file
from reach_rl_ros.robot import joint_motion, urdf
text = urdf.urdf_text("", "")
motion = joint_motion.JointMotion(joint_motion.parse_urdf_joints(text), ["right_elbow_joint"])
assert motion.command([9.0])[0].joint == "right_elbow_joint"
assert "rate_hz: 100.0" in params_file.params_yaml("arm_sim")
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
    rule_fields = {f.name for f in dataclasses.fields(CoachRule)}
    rule = {k: v for k, v in kwargs.items() if k in rule_fields}
    rest = {k: v for k, v in kwargs.items() if k not in rule_fields}
    with pytest.raises(ConfigError, match=re.escape(needle)):
        LearnerCoachingConfig(coach_rule=CoachRule(**rule), **rest)


def test_learner_coaching_parameters_are_the_rule_fields_in_the_old_order() -> None:
    specs = [s for s in parameter_specs(LearnerNodeConfig()) if s.name.startswith("coaching.")]
    assert [s.name for s in specs] == [
        "coaching.variant", "coaching.trials", "coaching.discount", "coaching.no_recurrence_p",
        "coaching.punish_units", "coaching.flip_at_release", "coaching.max_steps",
        "coaching.coach_timeout_s", "coaching.hand_over_below"]
    by_name = {s.name: s for s in specs}
    assert by_name["coaching.variant"].path == ("coaching", "coach_rule", "variant")
    assert by_name["coaching.variant"].constraints == (
        "one of euclidean, directional, no_recurrence")
    assert by_name["coaching.discount"].range == (0.0, 1.0)
    assert by_name["coaching.discount"].description == "γ of eq. 8 while coached"
    cfg = apply_values(LearnerNodeConfig(), specs, {"coaching.variant": "no_recurrence",
                                                    "coaching.punish_units": "teacher",
                                                    "coaching.trials": 3})
    assert cfg.coaching.coach_rule == CoachRule(variant="no_recurrence", punish_units="teacher")
    assert cfg.coaching.trials == 3
    with pytest.raises(ConfigError, match=re.escape("coaching.no_recurrence_p")):
        apply_values(LearnerNodeConfig(), specs, {"coaching.no_recurrence_p": "both"})


def test_a_learner_with_reward_c1_needs_the_ramp_to_reach_past_the_target() -> None:
    """C1's ramp rises to the touch reward at the target's surface: a distance offset inside
    the target radius is refused with the two fields named, before any agent is made."""
    from reach_rl_ros.config import RewardConfig
    from reach_rl_ros.config.nodes import LearnerNodeConfig

    LearnerNodeConfig(reward=RewardConfig(structure="C1"))
    with pytest.raises(ConfigError, match=r"distance_offset .* must exceed target_radius"):
        LearnerNodeConfig(reward=RewardConfig(structure="C1", distance_offset=0.05),
                          target_radius=0.08)

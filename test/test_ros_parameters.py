"""reach_rl_ros.config.ros_parameters: config dataclasses as ROS parameter specs and back."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import pytest

from reach_rl_ros.config import (
    ActionConfig,
    ConfigError,
    ExperimentConfig,
    RewardConfig,
)
from reach_rl_ros.config.nodes import ArmSimConfig
from reach_rl_ros.config.ros_parameters import (
    DESCRIPTIONS,
    FIELD_CONSTRAINTS,
    ORDER,
    PREFIX,
    RANGES,
    apply_values,
    field_docs,
    param,
    parameter_specs,
)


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


@dataclasses.dataclass(frozen=True)
class _Leaf:
    a: float = 1.0
    b: str = "x"


@dataclasses.dataclass(frozen=True)
class _Middle:
    leaf: _Leaf = dataclasses.field(
        default_factory=_Leaf,
        metadata={PREFIX: "", DESCRIPTIONS: {"a": "the a"}, RANGES: {"a": (0.0, 2.0)},
                  FIELD_CONSTRAINTS: {"b": "one letter"}})
    c: int = param(3, "the c")


@dataclasses.dataclass(frozen=True)
class _Root:
    mid: _Middle = dataclasses.field(default_factory=_Middle,
                                     metadata={ORDER: ("c", "b")})


def test_flattened_sections_take_metadata_and_an_order() -> None:
    specs = parameter_specs(_Root())
    assert [s.name for s in specs] == ["mid.c", "mid.b", "mid.a"]  # listed, then field order
    by_name = {s.name: s for s in specs}
    assert by_name["mid.a"].path == ("mid", "leaf", "a")
    assert by_name["mid.a"].description == "the a" and by_name["mid.a"].range == (0.0, 2.0)
    assert by_name["mid.b"].constraints == "one letter"
    assert by_name["mid.c"].description == "the c" and by_name["mid.c"].constraints == ""
    new = apply_values(_Root(), specs, {"mid.a": 1.5, "mid.c": 4})
    assert new == _Root(mid=_Middle(leaf=_Leaf(a=1.5), c=4))
    assert [s.name for s in parameter_specs(_Middle())] == ["a", "b", "c"]  # no order: fields

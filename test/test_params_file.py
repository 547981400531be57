"""reach_rl_ros.config.params_file: the nodes' params files in config/ and their command."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.config import ConfigError
from reach_rl_ros.config.nodes import NODE_CONFIGS
from reach_rl_ros.config.params_file import _yaml_scalar, main, params_yaml
from reach_rl_ros.config.ros_parameters import parameter_specs

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("node", sorted(NODE_CONFIGS))
def test_committed_params_files_are_the_generated_defaults(node: str) -> None:
    committed = (ROOT / "config" / f"{node}.yaml").read_text()
    assert committed == params_yaml(node), \
        f"regenerate: python -m reach_rl_ros.config.params_file {node} > config/{node}.yaml"
    data = yaml.safe_load(committed)
    assert list(data) == ["/**"] and list(data["/**"]) == ["ros__parameters"]  # any namespace
    values = data["/**"]["ros__parameters"]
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


def test_params_files_name_their_command() -> None:
    for node in NODE_CONFIGS:
        assert (f"#   python -m reach_rl_ros.config.params_file {node} > config/{node}.yaml"
                in params_yaml(node).splitlines())


def test_a_named_section_for_files_joined_in_one() -> None:
    """The demo joins the four files in one: each keeps its node's name there (their
    parameters differ, e.g. weights_file), and the /** note is left out."""
    text = params_yaml("coach", section="coach")
    data = yaml.safe_load(text)
    assert list(data) == ["coach"]
    assert data["coach"] == yaml.safe_load(params_yaml("coach"))["/**"]
    assert "Keyed /**" not in text

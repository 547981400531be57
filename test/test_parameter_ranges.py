"""Every numeric parameter of every node has a finite closed range, the config agrees with it.

A parameter without a range, or with an open-ended one, lets one ``ros2 param set`` (or a typo
in a params file) hang a node: ``ik_max_iterations`` at 1e9 made one unreachable command take
minutes. So for each int/float parameter (and each numeric array, whose items the range bounds)
of the four node configs:

- the spec has a range ``(low, high)``, both finite, low <= high, and the default lies in it;
- the ROS descriptor carries it (a scalar's integer/floating-point range, which rclpy checks
  before the config sees a value; an array's ``additional_constraints`` text);
- the config refuses what lies beyond it (the next float, or the next integer, past either
  end), so the range is what the config accepts, not a looser decoration of it;
- and, for a scalar, the config accepts each end or the next value inside it (an open end
  such as a step length of exactly 0), unless that end depends on another field
  (:data:`CROSS_FIELD`): the range is not wider than the config either.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from reach_rl_ros.config.nodes import NODE_CONFIGS
from reach_rl_ros.config.ros_parameters import ParameterSpec, apply_values, parameter_specs
from reach_rl_ros.config.validation import ConfigError

NUMERIC = ("int", "float", "int_array", "float_array")
SPECS = [(node, spec) for node, cls in NODE_CONFIGS.items()
         for spec in parameter_specs(cls()) if spec.kind in NUMERIC]


CROSS_FIELD = {  # an end of the range the config accepts only with other fields changed too
    ("learner", "kernels.cell_size", "high"): "at most kernels.space_size",
    ("learner", "kernels.diameter_min", "high"): "at most kernels.diameter_max",
    ("learner", "kernels.diameter_max", "low"): "at least kernels.diameter_min",
    ("learner", "target_field.diameter_min", "high"): "at most target_field.diameter_max",
    ("learner", "target_field.diameter_max", "low"): "at least target_field.diameter_min",
    ("learner", "kernels.cell_size", "low"): "at least kernels.space_size / 64",
    ("learner", "kernels.space_size", "low"): "at least kernels.cell_size",
    ("kinematics", "reach_tolerance_m", "low"): "at least ik_tolerance_m",
    ("kinematics", "ik_tolerance_m", "high"): "at most reach_tolerance_m",
}
"""Arrays are left out of that check: their items constrain each other (unit vectors, bounds
below bounds)."""


def _id(item: tuple[str, ParameterSpec]) -> str:
    return f"{item[0]}:{item[1].name}"


def test_every_node_has_numeric_parameters_to_check() -> None:
    nodes = {node for node, _ in SPECS}
    assert nodes == set(NODE_CONFIGS)
    names = {f"{node}:{spec.name}" for node, spec in SPECS}
    assert {"kinematics:ik_max_iterations", "arm_sim:rate_hz", "learner:kernels.count",
            "coach:step_length", "arm_sim:initial_positions_deg"} <= names


def _beyond(spec: ParameterSpec, value: float, up: bool) -> float | int:
    """The next value of the spec's item type past ``value``."""
    if spec.kind.startswith("int"):
        return int(value) + (1 if up else -1)
    return math.nextafter(float(value), math.inf if up else -math.inf)


def _with_item(spec: ParameterSpec, item: float | int, index: int) -> Any:
    """The spec's default with one item replaced (a one-item array for an empty default)."""
    if not spec.kind.endswith("_array"):
        return item
    values = list(spec.default) or [item]
    values[index] = item
    return values


@pytest.mark.parametrize("item", SPECS, ids=[_id(s) for s in SPECS])
def test_a_numeric_parameter_has_a_finite_range_the_config_agrees_with(
        item: tuple[str, ParameterSpec]) -> None:
    from reach_rl_ros.nodes.parameters import descriptor_of  # rclpy: only here

    node, spec = item
    where = f"{node} parameter {spec.name}"
    assert spec.range is not None, f"{where} has no range"
    low, high = spec.range
    assert math.isfinite(low) and math.isfinite(high) and low <= high, \
        f"{where}: range {spec.range} is not finite and closed"
    defaults = spec.default if spec.kind.endswith("_array") else [spec.default]
    assert all(low <= v <= high for v in defaults), \
        f"{where}: default {spec.default} lies outside {spec.range}"

    descriptor = descriptor_of(spec)
    if spec.kind == "float":
        (ros,) = descriptor.floating_point_range
        assert (ros.from_value, ros.to_value) == (float(low), float(high)), where
    elif spec.kind == "int":
        (ros,) = descriptor.integer_range
        assert (ros.from_value, ros.to_value) == (int(low), int(high)), where
    else:
        assert f"each value in [{low}, {high}]" in descriptor.additional_constraints, where

    cls = NODE_CONFIGS[node]
    config = cls()
    specs = parameter_specs(config)
    indices = range(max(1, len(spec.default))) if spec.kind.endswith("_array") else [0]
    for index in indices:
        for bound, up in ((low, False), (high, True)):
            value = _with_item(spec, _beyond(spec, bound, up), index)
            with pytest.raises(ConfigError):
                apply_values(config, specs, {spec.name: value})
                pytest.fail(f"{where} = {value!r} lies beyond its range {spec.range} but the "
                            f"config accepts it")
    # ... and a scalar's range is no wider than the config: each end, or the next value inside
    # it (an open end), is accepted, unless that end depends on another field.
    for bound, end in ((low, "low"), (high, "high")):
        if spec.kind.endswith("_array") or (node, spec.name, end) in CROSS_FIELD:
            continue
        inside = _beyond(spec, bound, end == "low")
        accepted = []
        for value in (bound, inside):
            try:
                apply_values(config, specs, {spec.name: _with_item(spec, value, 0)})
                accepted.append(value)
            except ConfigError:
                pass
        assert accepted, f"{where}: the config refuses both {bound!r} and {inside!r}, so the " \
                         f"range {spec.range} is wider than what it accepts"


def test_the_ik_iteration_budget_is_bounded() -> None:
    """The issue's case: ik_max_iterations at 1e9 hung the kinematics node."""
    config = NODE_CONFIGS["kinematics"]()
    specs = parameter_specs(config)
    (spec,) = [s for s in specs if s.name == "ik_max_iterations"]
    assert spec.range is not None and spec.range[1] <= 1000
    for value in (10**9, spec.range[1] + 1, 0):
        with pytest.raises(ConfigError, match="ik_max_iterations"):
            apply_values(config, specs, {"ik_max_iterations": value})
    assert apply_values(config, specs, {"ik_max_iterations": spec.range[1]}
                        ).arm.ik_max_iterations == spec.range[1]

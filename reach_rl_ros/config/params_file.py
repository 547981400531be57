"""The nodes' ROS 2 params files (``config/<node>.yaml``): every parameter at its default,
commented with its description, range and whether it is read-only.

Regenerate one with ``python -m reach_rl_ros.config.params_file learner > config/learner.yaml``
(likewise ``arm_sim``, ``kinematics`` and ``coach``); a test checks the committed files.
Each file's section is ``/**`` (:data:`SECTION`), so it is meant for one node at a time.
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from collections.abc import Sequence
from typing import Any

from reach_rl_ros.config.nodes import NODE_CONFIGS
from reach_rl_ros.config.ros_parameters import parameter_specs
from reach_rl_ros.config.validation import ConfigError, finite


def _yaml_scalar(value: Any) -> str:
    """A YAML scalar that rcl's params parser and PyYAML both read back as the same type."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        finite("value", value)
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"  # PyYAML reads 1e-09 as a string
        return text
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    raise TypeError(f"not a parameter value: {value!r}")


SECTION = "/**"
"""Every params file's one section: rcl's wildcard for any node in any namespace, so that
``-r __ns:=/robot1`` or a launch file's ``namespace=``/``name=`` need no edited copy."""


def params_yaml(node_name: str, section: str = SECTION) -> str:
    """The ROS 2 params file of a node with every parameter at its default, commented, under
    ``section`` (default ``/**``; the node's name where several nodes' files are joined in one,
    as the demo does, since their parameters differ)."""
    if node_name not in NODE_CONFIGS:
        raise ConfigError(f"unknown node {node_name!r}; known: {', '.join(NODE_CONFIGS)}")
    cls = NODE_CONFIGS[node_name]
    lines = [f"# {node_name} node parameters at their defaults "
             f"(reach_rl_ros.config.nodes.{cls.__name__}).",
             "# Regenerate with",
             f"#   python -m reach_rl_ros.config.params_file {node_name} > config/{node_name}.yaml",
             *(["# Keyed /** so that it applies under any namespace and node name: give it to "
                "the",
                f"# {node_name} node alone (--params-file, or parameters= of a launch file's "
                "Node)."] if section == SECTION else []),
             section + ":", "  ros__parameters:"]
    for spec in parameter_specs(cls()):
        notes = [spec.description.rstrip(".")] if spec.description else []
        if spec.range is not None:
            each = "each value in" if spec.kind.endswith("_array") else "range"
            notes.append(f"{each} [{spec.range[0]}, {spec.range[1]}]")
        if spec.read_only:
            notes.append("read-only at run time")
        if notes:
            wrapped = textwrap.wrap("; ".join(notes), width=100 - len("    # "))
            lines.extend(f"    # {line}" for line in wrapped)
        if isinstance(spec.default, list):
            items = [_yaml_scalar(v) for v in spec.default]
            flow = f"    {spec.name}: [{', '.join(items)}]"
            if len(flow) <= 100:
                lines.append(flow)
            else:
                lines.append(f"    {spec.name}:")
                lines.extend(f"      - {item}" for item in items)
        else:
            lines.append(f"    {spec.name}: {_yaml_scalar(spec.default)}")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Print a node's default params file.")
    parser.add_argument("node", choices=sorted(NODE_CONFIGS))
    args = parser.parse_args(argv)
    sys.stdout.write(params_yaml(args.node))
    return 0


if __name__ == "__main__":
    sys.exit(main())

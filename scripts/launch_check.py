"""Evaluate launch/reach.launch.py with the real ``launch`` and ``launch_ros`` (not a test module).

    PYTHONPATH=<launch, launch_ros, osrf_pycommon sources> \
        python scripts/launch_check.py [name:=value ...]

prints one JSON object per node that would start. Run by hand where the launch packages are
importable (a ROS 2 install, or their sources); not part of the suite, which checks the launch
file statically (test/test_packaging.py).

The package's share folder is faked: an ament prefix in a temporary folder whose
share/reach_rl_ros links to this checkout's config/, urdf/ and rviz/. Every launch argument is
declared and conditions are evaluated as ``ros2 launch`` would; each Node that would start has
its substitutions performed (name, namespace, parameters, remappings, arguments) but is not
run. Its parameters: files are named, the dicts launch_ros writes to temporary files are read.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fake_share(prefix: Path) -> None:
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "reach_rl_ros").write_text("")
    share = prefix / "share" / "reach_rl_ros"
    share.mkdir(parents=True)
    for folder in ("config", "urdf", "rviz", "launch"):
        (share / folder).symlink_to(ROOT / folder)


def main(argv: list[str]) -> int:
    import yaml
    from launch import LaunchContext, LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions
    from launch_ros.actions import Node

    with tempfile.TemporaryDirectory() as tmp:
        prefix = Path(tmp) / "install"
        fake_share(prefix)
        os.environ["AMENT_PREFIX_PATH"] = str(prefix)
        spec = importlib.util.spec_from_file_location("reach_launch",
                                                      ROOT / "launch" / "reach.launch.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
        assert isinstance(description, LaunchDescription)
        context = LaunchContext(argv=argv)
        for arg in argv:
            name, value = arg.split(":=", 1)
            context.launch_configurations[name] = value
        out = []
        for entity in description.entities:
            if isinstance(entity, DeclareLaunchArgument):
                entity.visit(context)  # sets the default of what argv did not give
                out.append({"argument": entity.name, "default": entity.default_value is not None
                            and "".join(s.perform(context) for s in entity.default_value)})
                continue
            assert isinstance(entity, Node), entity
            condition = entity.condition
            if condition is not None and not condition.evaluate(context):
                continue
            entity._perform_substitutions(context)
            params = []
            for argument, is_file in entity._Node__expanded_parameter_arguments or []:
                if not is_file:
                    params.append({"rule": argument})
                elif str(argument).startswith(str(prefix)):
                    params.append({"file": os.path.relpath(argument, prefix)})
                else:  # a dict of the launch file, written by launch_ros
                    params.append({"values": yaml.safe_load(Path(argument).read_text())})
            arguments = [perform_substitutions(context, normalize_to_list_of_substitutions(a))
                         for a in entity._Node__arguments or []]
            out.append({"package": entity.node_package, "executable": entity.node_executable,
                        "name": entity.node_name, "namespace": entity.expanded_node_namespace,
                        "parameters": params, "remappings": entity.expanded_remapping_rules,
                        "arguments": [a.replace(str(prefix), "<prefix>") for a in arguments]})
        json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

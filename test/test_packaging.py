"""Packaging checks: package.xml, setup.cfg, pyproject.toml and a real colcon build."""

import configparser
import importlib.util
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = "reach_rl_ros"


def test_package_xml_is_valid_format_3_ament_python():
    catkin_pkg_package = pytest.importorskip("catkin_pkg.package")
    warnings: list[str] = []
    package = catkin_pkg_package.parse_package(str(REPO / "package.xml"), warnings=warnings)
    assert warnings == []
    package.validate(warnings=warnings)
    assert warnings == []
    assert package.package_format == 3
    assert package.name == PKG
    assert package.version == "0.1.0"
    assert package.get_build_type() == "ament_python"
    assert [str(lic) for lic in package.licenses] == ["Apache-2.0"]
    assert package.maintainers and all(m.email for m in package.maintainers)
    exec_depends = {dep.name for dep in package.exec_depends}
    assert {
        "rclpy",
        "std_msgs",
        "sensor_msgs",
        "geometry_msgs",
        "visualization_msgs",
        "std_srvs",
        "pinocchio",
        "python3-numpy",
    } <= exec_depends


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    config = configparser.RawConfigParser()
    assert config.read(REPO / "setup.cfg") == [str(REPO / "setup.cfg")]
    assert config.get("develop", "script_dir") == f"$base/lib/{PKG}"
    assert config.get("install", "install_scripts") == f"$base/lib/{PKG}"


def test_ament_resource_marker_exists():
    assert (REPO / "resource" / PKG).is_file()


def test_pyproject_holds_tool_config_only():
    data = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert "build-system" not in data
    assert "project" not in data
    assert set(data["tool"]["pytest"]["ini_options"]["testpaths"]) == {"test"}


def _colcon_available() -> bool:
    venv_colcon = Path(sys.prefix) / "bin" / "colcon"
    return venv_colcon.exists() or (
        importlib.util.find_spec("colcon_core") is not None and shutil.which("colcon") is not None
    )


@pytest.mark.ros
@pytest.mark.skipif(
    not _colcon_available(), reason="colcon is not installed (pip install -r requirements-dev.txt)"
)
def test_colcon_build_and_ament_index():
    env = dict(os.environ)
    if (Path(sys.prefix) / "bin" / "colcon").exists():
        env["VENV"] = sys.prefix  # use the interpreter running the tests and its colcon
    result = subprocess.run(
        ["bash", str(REPO / "scripts" / "colcon_check.sh")],
        cwd=REPO,
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, output
    assert "(ros.ament_python)" in output
    assert "colcon_check: OK" in output


def test_launch_file_compiles_and_names_the_installed_nodes():
    """The launch file cannot run here (no launch/launch_ros on PyPI); check what can be."""
    import py_compile

    launch = REPO / "launch" / "reach.launch.py"
    py_compile.compile(str(launch), doraise=True)
    text = launch.read_text()
    setup = (REPO / "setup.py").read_text()
    for node in ("arm_sim", "kinematics", "learner", "coach"):
        assert f"executable='{node}'" in text
        assert f"'{node} = reach_rl_ros.nodes." in setup
        assert f"'{node}.yaml'" in text and (REPO / "config" / f"{node}.yaml").is_file()


def test_launch_file_starts_the_robot_graph_with_namespace_and_sim_time():
    """robot_state_publisher (the packaged URDF as robot_description, joint_states), RViz with
    use_rviz, and namespace/use_sim_time for every node; the kinematics node leaves
    robot_description to robot_state_publisher."""
    import ast

    text = (REPO / "launch" / "reach.launch.py").read_text()
    tree = ast.parse(text)
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    declared = {c.args[0].value for c in calls
                if getattr(c.func, "id", None) == "DeclareLaunchArgument"}
    assert {"use_sim", "use_coach", "learner_mode", "use_rviz", "namespace",
            "use_sim_time", "real_time_factor"} <= declared
    nodes = [c for c in calls if getattr(c.func, "id", None) == "Node"]
    keywords = [{k.arg: k.value for k in node.keywords} for node in nodes]
    packages = [ast.literal_eval(k["package"]) for k in keywords]
    assert packages.count("reach_rl_ros") == 4
    assert "robot_state_publisher" in packages and "rviz2" in packages
    for node in keywords:
        assert ast.unparse(node["namespace"]) == "namespace"
        assert "use_sim_time" in ast.unparse(node["parameters"])
    executables = [ast.literal_eval(k["executable"]) for k in keywords]
    sim_params = ast.unparse(keywords[executables.index("arm_sim")]["parameters"])
    assert "'publish_clock': ParameterValue(LaunchConfiguration('use_sim_time')" in sim_params
    assert "LaunchConfiguration('real_time_factor')" in sim_params
    rsp = keywords[packages.index("robot_state_publisher")]
    assert "'robot_description'" in ast.unparse(rsp["parameters"])
    assert "joint_states" in ast.unparse(rsp["remappings"])
    assert "'armar3.urdf'" in text
    rviz = keywords[packages.index("rviz2")]
    assert ast.unparse(rviz["condition"]) == "IfCondition(use_rviz)"
    assert "'reach.rviz'" in ast.unparse(rviz["arguments"])
    assert "'publish_robot_description': False" in text


def test_package_xml_names_what_the_launch_file_and_nodes_use():
    text = (REPO / "package.xml").read_text()
    for dep in ("launch", "launch_ros", "robot_state_publisher", "rviz2", "diagnostic_msgs",
                "trajectory_msgs", "lifecycle_msgs", "ament_index_python"):
        assert f"<exec_depend>{dep}</exec_depend>" in text, dep


def test_setup_installs_the_rviz_config():
    setup_text = (REPO / "setup.py").read_text()
    assert "('rviz', 'rviz/*.rviz')" in setup_text
    assert (REPO / "rviz" / "reach.rviz").is_file()


def test_rviz_config_shows_robot_tf_target_and_hand_path():
    """rviz/reach.rviz (RViz 2, Jazzy keys): the robot model from robot_description, TF, the
    target marker and the vector field (both transient local, as the learner publishes them),
    fixed frame base_link. Topics are relative, so RViz in a namespace shows that robot."""
    import yaml

    config = yaml.safe_load((REPO / "rviz" / "reach.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "base_link"
    assert {p["Class"] for p in config["Panels"]} >= {"rviz_common/Displays"}
    displays = {d["Class"]: d for d in manager["Displays"]}
    assert {"rviz_default_plugins/RobotModel", "rviz_default_plugins/TF",
            "rviz_default_plugins/Marker", "rviz_default_plugins/MarkerArray"} <= set(displays)
    assert all(d["Enabled"] is True and d["Value"] is True and d["Name"]
               for d in displays.values())
    robot = displays["rviz_default_plugins/RobotModel"]
    assert robot["Description Source"] == "Topic"
    topics = {
        "rviz_default_plugins/RobotModel": ("Description Topic", "robot_description"),
        "rviz_default_plugins/Marker": ("Topic", "learner/target_marker"),
        "rviz_default_plugins/MarkerArray": ("Topic", "learner/vector_field"),
    }
    for cls, (key, topic) in topics.items():
        qos = displays[cls][key]
        assert qos["Value"] == topic, cls
        assert not qos["Value"].startswith("/"), cls  # relative: namespaces work
        assert qos["Durability Policy"] == "Transient Local", cls
        assert qos["Reliability Policy"] == "Reliable", cls
        assert qos["History Policy"] == "Keep Last" and qos["Depth"] >= 1, cls
    assert manager["Views"]["Current"]["Class"] == "rviz_default_plugins/Orbit"

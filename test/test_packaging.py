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

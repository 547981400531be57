"""The URDF a node loads (the arm simulator's and the kinematics node's ``urdf_path`` and
``robot_description`` parameters)."""

from __future__ import annotations

from pathlib import Path

from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.robot.armar3_urdf import build_urdf


def urdf_text(urdf_path: str, robot_description: str) -> str:
    """The URDF XML a node loads: robot_description when set, else the file at urdf_path,
    else the packaged ARMAR-III model. A missing file is a ConfigError naming the field."""
    if robot_description.strip():
        return robot_description
    if urdf_path:
        try:
            return Path(urdf_path).expanduser().read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"urdf_path: cannot read {urdf_path!r}: {exc.strerror}") from exc
    return build_urdf()

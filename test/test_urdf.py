"""reach_rl_ros.robot.urdf: the URDF a node loads."""

from __future__ import annotations

from pathlib import Path

import pytest

from reach_rl_ros.config.validation import ConfigError
from reach_rl_ros.robot.armar3_urdf import build_urdf
from reach_rl_ros.robot.urdf import urdf_text


def test_urdf_text_prefers_robot_description(tmp_path: Path) -> None:
    assert urdf_text("", "<robot name='x'/>") == "<robot name='x'/>"
    assert urdf_text("/nonexistent.urdf", "<robot name='x'/>") == "<robot name='x'/>"
    path = tmp_path / "r.urdf"
    path.write_text("<robot name='y'/>")
    assert urdf_text(str(path), "  ") == "<robot name='y'/>"
    assert urdf_text("", "") == build_urdf()
    with pytest.raises(ConfigError, match="urdf_path"):
        urdf_text(str(tmp_path / "missing.urdf"), "")

"""The nodes' executor choice: the events executor by default, rclpy's Python executor on
request or when this rclpy lacks ``rclpy.experimental``; a node on the fallback still works."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path

import pytest
from rosgraph import RosGraph
from sensor_msgs.msg import JointState

from reach_rl_ros.nodes import EXECUTOR_ENV, executor_kind

pytestmark = pytest.mark.ros


def test_events_by_default_single_on_request(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind() == "events"
    monkeypatch.setenv(EXECUTOR_ENV, " Single ")
    assert executor_kind() == "single"
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(ValueError, match=EXECUTOR_ENV):
        executor_kind()


def test_falls_back_without_rclpy_experimental(monkeypatch: pytest.MonkeyPatch) -> None:
    """rclpy on Jazzy has the events executor since 7.1.4; older installs must still run."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rclpy.experimental" else real(name, *a))
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind() == "single"


@pytest.fixture
def graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[RosGraph]:
    monkeypatch.setenv(EXECUTOR_ENV, "single")  # the node processes inherit it
    with RosGraph(tmp_path) as g:
        yield g


def test_node_on_the_fallback_executor_answers_and_stops_cleanly(graph: RosGraph) -> None:
    sim = graph.start("arm_sim")
    states = graph.probe.subscribe(JointState, "joint_states")
    assert graph.probe.spin_until(lambda: len(states) > 0, 15.0), sim.describe()
    result, = graph.probe.set_parameters("arm_sim", {"rate_hz": 50.0})
    assert result.successful, result.reason
    # leaving the graph sends SIGINT and requires exit code 0

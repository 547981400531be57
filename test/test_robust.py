"""node_logic.robust: the callback guard, warnings throttled per cause, readable numbers."""

from __future__ import annotations

import types

import pytest

from reach_rl_ros.node_logic import robust
from reach_rl_ros.node_logic.robust import FaultLog, readable


class Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def warning(self, text: str) -> None:
        self.lines.append(("warn", text))

    def error(self, text: str) -> None:
        self.lines.append(("error", text))


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_warnings_are_throttled_per_cause_not_per_node() -> None:
    log, clock = Logger(), Clock()
    faults = FaultLog(log, every_s=2.0, clock=clock)
    faults.warn("target_pose.position", "target_pose: position out of range")
    faults.warn("target_pose.position", "target_pose: position out of range")  # throttled
    faults.warn("hand_pose.frame", "hand_pose: wrong frame")  # another cause: logged
    clock.now = 2.5
    faults.warn("target_pose.position", "target_pose: position out of range")
    assert [text for _, text in log.lines] == [
        "target_pose: position out of range", "hand_pose: wrong frame",
        "target_pose: position out of range (3 times so far)"]
    assert faults.counts["target_pose.position"] == 3
    assert faults.dropped == 4
    assert faults.last_fault == "target_pose: position out of range"


def test_the_guard_logs_an_unexpected_error_and_keeps_going(monkeypatch) -> None:
    monkeypatch.setattr(robust, "CAUGHT", [])
    log = Logger()
    faults = FaultLog(log)
    seen = []

    def callback(msg: object) -> None:
        if msg is None:
            raise RuntimeError("boom")
        seen.append(msg)

    guarded = faults.guard("target_pose", callback)
    guarded(None)
    guarded("fine")
    assert seen == ["fine"]
    assert faults.errors == 1
    level, text = log.lines[0]
    assert level == "error" and "target_pose: unexpected RuntimeError: boom" in text
    assert "Traceback" in text
    assert [name for name, _ in robust.CAUGHT] == ["target_pose"]


def test_a_guarded_service_answers_with_the_reason(monkeypatch) -> None:
    monkeypatch.setattr(robust, "CAUGHT", [])
    faults = FaultLog(Logger())

    def service(request: object, response: object) -> object:
        raise KeyError("weights")

    response = types.SimpleNamespace(success=True, message="")
    assert faults.guard("~/load", service)(object(), response) is response
    assert response.success is False and "KeyError" in response.message


@pytest.mark.parametrize(("value", "shown"), [
    (1e308, "1e+308"), (float("nan"), "nan"), (-float("inf"), "-inf"), (5e-324, "4.941e-324"),
    (0.123456789, "0.1235"), (7, "7"), (10**20, "1e+20"), (True, "True"),
    ([0.5, 1e155, -2.0], "[0.5, 1e+155, -2]"), (list(range(10)), "[0, 1, 2, 3, 4, 5, 6, 7, …]")])
def test_numbers_are_printed_readably(value: object, shown: str) -> None:
    assert readable(value) == shown


def test_the_status_follows_the_latest_faults(monkeypatch) -> None:
    monkeypatch.setattr(robust, "CAUGHT", [])
    clock = Clock()
    faults = FaultLog(Logger(), clock=clock)
    assert faults.status() == ("OK", "running")
    faults.warn("hand_pose.frame", "hand_pose: wrong frame")
    assert faults.status() == ("WARN", "hand_pose: wrong frame")
    faults.guard("timer", lambda: 1 / 0)()
    level, message = faults.status()
    assert level == "ERROR" and "ZeroDivisionError" in message
    clock.now = 11.0
    assert faults.status() == ("OK", "running")  # nothing in the last 10 s
    values = faults.values()
    assert values["dropped"] == "1" and values["errors"] == "1"
    assert values["dropped hand_pose.frame"] == "1"

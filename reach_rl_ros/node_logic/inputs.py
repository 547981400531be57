"""What a node takes from a message: every value checked against a finite, physical range.

A finite value can still break the core: a target at 1e155 m passes ``isfinite`` and then its
squared distance overflows to inf ("distance must be finite"). So each value taken from a
message is bounded before the logic sees it, and anything else is refused with an
:class:`InputError` naming the topic, the field and the bound (numbers printed by
:func:`~reach_rl_ros.node_logic.robust.readable`). The nodes turn an InputError into a
warning (:meth:`~reach_rl_ros.node_logic.robust.FaultLog.warn`, cause ``topic.field``) and
drop the message; the logic's entry points raise nothing else for bad input.

The bounds:

* positions (target_pose, hand_pose): 3 finite metres within ``workspace_radius_m`` of the base
  frame's origin (a node parameter, default a few metres);
* arm parameters (arm_parameter_states, arm_parameter_command_refused): 4 finite radians within
  ±:data:`MAX_ANGLE_RAD` (beyond the learner's box they are still taken and clipped there);
* coach steps (coach_command): 4 finite radians whose length in kernel units is at most
  :data:`COACH_STEP_FACTOR` times the learner's ``action.step_length``;
* stamps: ``0 <= sec <= 2**31 - 1``, ``nanosec < 10**9``, and not more than
  :data:`FUTURE_STAMP_S` ahead of the node's clock. Stale stamps are taken as they are (an
  unstamped message has stamp 0; a stale coach step simply does not count as fresh);
* frames: exactly the configured ``base_frame``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from reach_rl_ros.node_logic.robust import readable
from reach_rl_ros.robot.joint_motion import positions_by_name
from reach_rl_ros.robot.sf_params import PARAMETER_NAMES

MAX_ANGLE_RAD = 4.0 * math.pi
"""Largest arm-parameter magnitude taken from a message (radians): two turns either way."""
COACH_STEP_FACTOR = 4.0
"""A coach step longer than this many learner step lengths (kernel units) is refused; the
coach normalises its steps to its own step length, which should be the learner's."""
FUTURE_STAMP_S = 60.0
"""A stamp further than this ahead of the node's clock (s) is refused."""
MAX_STAMP_SEC = 2**31 - 1


class InputError(ValueError):
    """A message value outside what the logic takes: the message is dropped with a warning.
    ``cause`` (``topic.field``, with ``.workspace``, ``.range`` or ``.length`` for a value
    beyond its bound) is what the warning is throttled and counted by."""

    def __init__(self, topic: str, field: str, text: str) -> None:
        super().__init__(text)
        self.topic = topic
        self.field = field

    @property
    def cause(self) -> str:
        return f"{self.topic}.{self.field}"


def numbers(topic: str, field: str, values: Any, size: int, what: str = "",
            unit: str = "") -> np.ndarray:
    """``values`` as ``size`` finite floats; InputError otherwise."""
    what = what or field
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(topic, field, f"dropped {topic}: {what} must be {size} numbers, got "
                                       f"{readable(values)}") from None
    if array.shape != (size,):
        got = f"{array.size} values" if array.ndim == 1 else f"shape {array.shape}"
        raise InputError(topic, field, f"dropped {topic}: {what} must be {size} numbers, got "
                                       f"{got}")
    if not np.all(np.isfinite(array)):
        raise InputError(topic, field, f"dropped {topic} {readable(array)}: {what} not finite "
                                       f"(expected {size} finite numbers{unit})")
    return array


def values_problem(data: Sequence[float], names: Sequence[str], bound: float,
                   bound_text: str) -> tuple[list[float], tuple[str, str] | None]:
    """A command array's values and, if it is not ``len(names)`` finite values within
    ±``bound``, what is wrong: (kind ``length``/``finite``/``range``, the detail naming each
    bad index; ``bound_text`` says the bound)."""
    if len(data) != len(names):
        return [], ("length", f"data has {len(data)} values")
    values = [float(v) for v in data]
    bad = [i for i, v in enumerate(values) if not math.isfinite(v)]
    if bad:
        return values, ("finite", ", ".join(f"data[{i}] ({names[i]}) = {readable(values[i])}"
                                            for i in bad) + " not finite")
    far = [i for i, v in enumerate(values) if abs(v) > bound]
    if far:
        return values, ("range", ", ".join(f"data[{i}] ({names[i]}) = {readable(values[i])}"
                                           for i in far) + f" beyond {bound_text}")
    return values, None


def position(topic: str, values: Any, workspace_radius_m: float, what: str = "position",
             field: str = "position") -> np.ndarray:
    """A point (base frame, m): 3 finite values within ``workspace_radius_m`` of the origin."""
    p = numbers(topic, field, values, 3, what, ", metres")
    distance = math.hypot(*p.tolist())  # no overflow on the way (1e155**2 would be inf)
    if not distance <= workspace_radius_m:
        raise InputError(topic, f"{field}.workspace", f"dropped {topic} {readable(p)}: {what} lies "
                                       f"{readable(distance)} m from the base origin, beyond "
                                       f"workspace_radius_m = {readable(workspace_radius_m)} m")
    return p


def angles(topic: str, values: Any, what: str = "arm parameters",
           field: str = "position") -> np.ndarray:
    """The four arm parameters (radians): finite and within ±:data:`MAX_ANGLE_RAD`."""
    r = numbers(topic, field, values, 4, what, f", radians: {', '.join(PARAMETER_NAMES)}")
    beyond = [f"{name} = {readable(v)}" for name, v in zip(PARAMETER_NAMES, r.tolist(), strict=True)
              if abs(v) > MAX_ANGLE_RAD]
    if beyond:
        raise InputError(topic, f"{field}.range", f"dropped {topic}: {what} beyond ±4π rad "
                                       f"(±{readable(MAX_ANGLE_RAD)}): {', '.join(beyond)}")
    return r


def parameter_state(names: Sequence[Any], positions: Sequence[Any],
                    topic: str = "arm_parameter_states") -> np.ndarray:
    """The four arm parameters (radians) of a JointState's name/position lists, looked up by
    name (unknown joints are ignored; a missing or repeated one is refused)."""
    try:
        radians = positions_by_name(list(names), list(positions), PARAMETER_NAMES)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(topic, "name" if "lacks" in str(exc) or "repeats" in str(exc)
                         else "position", f"dropped {topic}: {exc}") from None
    return angles(topic, radians)


def frame(topic: str, frame_id: Any, expected: str) -> None:
    """The message's header.frame_id must be ``expected``."""
    if frame_id != expected:
        raise InputError(topic, "header.frame_id",
                         f"dropped {topic} in frame {frame_id!r}: {topic} must be given in "
                         f"{expected!r}")


def stamp(topic: str, value: Any, now: float) -> tuple[int, int] | None:
    """A (sec, nanosec) stamp that a ROS time can hold, not far ahead of ``now`` (the node's
    clock, s); None passes (no stamp)."""
    if value is None:
        return None
    try:
        sec, nanosec = (int(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(topic, "header.stamp", f"dropped {topic}: stamp {value!r} is not "
                                                f"(sec, nanosec)") from None
    if not (0 <= sec <= MAX_STAMP_SEC and 0 <= nanosec < 10**9):
        raise InputError(topic, "header.stamp",
                         f"dropped {topic}: stamp sec = {readable(sec)}, nanosec = "
                         f"{readable(nanosec)} is no time (0 <= sec <= 2^31-1, "
                         f"nanosec < 1e9)")
    ahead = sec + nanosec * 1e-9 - now
    if ahead > FUTURE_STAMP_S:
        raise InputError(topic, "header.stamp",
                         f"dropped {topic}: stamp {sec}.{nanosec:09d} is {readable(ahead)} s "
                         f"ahead of this node's clock (more than {readable(FUTURE_STAMP_S)} s)")
    return sec, nanosec


def coach_step(values: Any, step_to_units: Any, step_length: float,
               topic: str = "coach_command") -> np.ndarray:
    """A coach's step (4 radians) no longer than :data:`COACH_STEP_FACTOR` step lengths in
    kernel units (``step_to_units`` maps a step in degrees to units)."""
    step = numbers(topic, "data", values, 4, "a coach command",
                   f", radians: {', '.join(PARAMETER_NAMES)}")
    limit = COACH_STEP_FACTOR * step_length
    degrees = np.degrees(np.clip(step, -MAX_ANGLE_RAD, MAX_ANGLE_RAD))
    length = float(np.linalg.norm(step_to_units(degrees)))
    if np.any(np.abs(step) > MAX_ANGLE_RAD) or not length <= limit:
        shown = "more than ±4π rad" if np.any(np.abs(step) > MAX_ANGLE_RAD) else \
            f"{readable(length)} units long"
        raise InputError(topic, "data.length", f"dropped {topic} {readable(step)}: the step is "
                                        f"{shown}, beyond {readable(COACH_STEP_FACTOR)} × "
                                        f"step length = {readable(limit)} units")
    return step


def beyond_reach(point: np.ndarray, shoulder: Sequence[float], reach_m: float) -> float:
    """How far (m) ``point`` lies beyond a sphere of radius ``reach_m`` around ``shoulder``;
    0 or less inside."""
    return float(np.linalg.norm(np.asarray(point, dtype=float)
                                - np.asarray(shoulder, dtype=float))) - reach_m


STAMP_PREFIX = "stamp "
"""A Float64MultiArray's layout label ``stamp <sec>.<nanosec>``: the state message a message
speaks of (coach_command: the state a step answers; arm_parameter_command_reached: the state
that showed the arrival)."""


def stamp_label(stamp: tuple[int, int]) -> str:
    """The layout label naming the state message (sec, nanosec)."""
    sec, nanosec = stamp
    return f"{STAMP_PREFIX}{int(sec)}.{int(nanosec):09d}"


def labelled_stamp(message: Any) -> tuple[int, int] | None:
    """The (sec, nanosec) a message's layout label names; None when it has none (e.g. another
    coach), so that the learner matches it by arrival time instead."""
    dims = getattr(getattr(message, "layout", None), "dim", None) or []
    label = getattr(dims[0], "label", "") if dims else ""
    if not label.startswith(STAMP_PREFIX):
        return None
    sec, _, nanosec = label[len(STAMP_PREFIX):].partition(".")
    if not (sec.isdigit() and nanosec.isdigit() and len(nanosec) == 9):
        return None
    return int(sec), int(nanosec)

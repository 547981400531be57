"""Safe joint commands without ROS: an IK result becomes a stream of small position steps.

A forward position controller jumps to whatever it is sent, so a joint command that lies far
from the last one moves the arm as fast as its motors can. :class:`CommandStream` sends the
way there instead: at every tick of the kinematics node's ``command_rate_hz`` timer one
command on the straight joint-space line from the previous command toward the goal, every
joint moved by at most its URDF velocity limit × ``velocity_scale`` × the time since the
previous command (all joints arrive together; the slowest one, relative to its limit,
decides). The time is the node's clock — sim time under ``use_sim_time`` — handed in as
seconds, so the stream is tested with a fake clock.

The time a step may use is capped at :data:`MAX_TICKS_PER_STEP` command periods: after a
pause (no goal for a while, a stalled timer) the next step is still a small one, never the
whole way at once. A clock that goes backwards (sim time restarted) makes no step and starts
timing afresh.

:func:`trajectory_time` is the same limit for a controller that interpolates itself
(joint_trajectory_controller): the ``time_from_start`` of one trajectory point.

:class:`ArrivalWatch` tells when the arm has arrived at a command's goal: the whole stream sent
and the measured joints at the goal (to :data:`EXACT_RAD`: a simulated arm), or within a
tolerance of it for :data:`ARRIVAL_STATES` joint states in a row (a real arm, which tracks
with an error). The kinematics node echoes that command then, so the learner learns from the
whole movement, not from a state on the way (a streamed arm pauses at every setpoint, so "the
arm stopped" is no sign of arrival; nor is one state near the goal while the last setpoint is
still on its way).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from reach_rl_ros.robot.joint_motion import straight_line_fraction

RESTART_AFTER_S = 1.0
"""A goal that comes this long (s) after the last command starts from the measured posture,
not from that command (the arm has settled wherever it is, or was moved meanwhile)."""
EXACT_RAD = 1e-9
"""Joints this close to the goal (radians) are at it: arrival at once."""
ARRIVAL_STATES = 3
"""Joint states in a row within the tolerance (not exactly at the goal) that mean arrival."""
MAX_TICKS_PER_STEP = 2.0
"""Longest time one step may use, in command periods (jitter of the timer is tolerated,
a long pause is not turned into one long jump)."""


def checked_limits(velocity_limits: Sequence[float], names: Sequence[str]) -> np.ndarray:
    """The velocity limits as an array; ValueError unless each is finite and > 0 (a joint
    without a limit cannot be commanded safely)."""
    limits = np.asarray(velocity_limits, dtype=float)
    if limits.shape != (len(names),):
        raise ValueError(f"expected {len(names)} velocity limits, got {limits.size}")
    bad = [f"{n} ({v})" for n, v in zip(names, limits.tolist())
           if not (math.isfinite(v) and v > 0.0)]
    if bad:
        raise ValueError(f"joints without a finite velocity limit > 0 in the URDF: "
                         f"{', '.join(bad)}")
    return limits


def trajectory_time(start: np.ndarray, goal: np.ndarray, speeds: np.ndarray) -> float:
    """Seconds from ``start`` to ``goal`` with no joint faster than its speed (the slowest
    joint decides); 0 when they are the same."""
    delta = np.abs(np.asarray(goal, dtype=float) - np.asarray(start, dtype=float))
    return float((delta / speeds).max()) if delta.size else 0.0


class CommandStream:
    """Position commands toward the latest goal, within the joints' speeds.

    ``velocity_limits`` (one per commanded joint, finite, > 0) times ``velocity_scale``
    ((0, 1]) are the top speeds; ``rate_hz`` is the command rate (for the step cap).
    """

    def __init__(self, velocity_limits: np.ndarray, velocity_scale: float,
                 rate_hz: float) -> None:
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        self.velocity_scale = float(velocity_scale)
        self.rate_hz = float(rate_hz)
        self.goal: np.ndarray | None = None
        self.last: np.ndarray | None = None
        """The last command sent (or the measured posture a stream starts from)."""
        self.last_time: float | None = None
        self.last_command_time: float | None = None
        self.sent = 0

    @property
    def speeds(self) -> np.ndarray:
        return self.velocity_limits * self.velocity_scale

    @property
    def active(self) -> bool:
        """Whether commands remain to be sent toward the goal."""
        return self.goal is not None and (self.last is None
                                          or not np.array_equal(self.last, self.goal))

    def set_goal(self, goal: np.ndarray, measured: np.ndarray | None, now: float) -> None:
        """Head for ``goal`` from the last command; with none yet (or none for
        :data:`RESTART_AFTER_S`), from ``measured`` (the arm's posture; then the first step
        is timed from ``now``)."""
        self.goal = np.array(goal, dtype=float)
        stale = self.last_command_time is None or not (
            0.0 <= now - self.last_command_time <= RESTART_AFTER_S)
        if self.last is None or (stale and measured is not None):
            start = self.goal if measured is None else np.asarray(measured, dtype=float)
            self.last = np.array(start, dtype=float)
            self.last_time = now

    def tick(self, now: float) -> np.ndarray | None:
        """The next command at time ``now`` (s), or None (at the goal, or no time passed)."""
        if self.goal is None or self.last is None or self.last_time is None:
            return None
        if now < self.last_time:  # the clock went back: time afresh, no step
            self.last_time = now
            return None
        if np.array_equal(self.last, self.goal):
            self.last_time = now
            return None
        dt = min(now - self.last_time, MAX_TICKS_PER_STEP / self.rate_hz)
        if dt <= 0.0:
            return None
        delta = self.goal - self.last
        fraction = straight_line_fraction(delta, self.speeds * dt)
        if fraction >= 1.0:
            command = self.goal.copy()  # exactly the goal, without rounding residue
        else:
            command = self.last + delta * fraction
            # rounding must not take a joint past its share (nor past the goal)
            reach = self.speeds * dt
            command = np.clip(command, self.last - reach, self.last + reach)
        self.last = command
        self.last_time = self.last_command_time = now
        self.sent += 1
        return command.copy()


class ArrivalWatch:
    """The command whose goal the arm is heading for, until it arrives there (once)."""

    def __init__(self, tolerance_rad: float) -> None:
        self.tolerance_rad = float(tolerance_rad)
        self.command: np.ndarray | None = None
        """The arm-parameter command being executed (None: none, or it arrived)."""
        self.goal: np.ndarray | None = None
        self._within = 0  # joint states in a row within the tolerance, the stream done

    def watch(self, command: np.ndarray, goal: np.ndarray) -> None:
        """A new command (its arm parameters) and its goal (joints): forget the old one."""
        self.command = np.array(command, dtype=float)
        self.goal = np.array(goal, dtype=float)
        self._within = 0

    def arrived(self, measured: np.ndarray | None, streaming: bool) -> np.ndarray | None:
        """The command, once, when nothing of its stream is left to send (``streaming``
        False) and ``measured`` (one joint state) is at its goal, or has been within the
        tolerance of it for :data:`ARRIVAL_STATES` states; else None."""
        if self.command is None or self.goal is None or measured is None or streaming:
            self._within = 0
            return None
        off = float(np.max(np.abs(np.asarray(measured, dtype=float) - self.goal)))
        self._within = self._within + 1 if off <= self.tolerance_rad else 0
        if off > EXACT_RAD and self._within < ARRIVAL_STATES:
            return None
        command, self.command, self.goal = self.command, None, None
        return command

"""The arm_sim node's logic without ROS: checked commands in, checked joint states out.

forward_position_controller/commands
    dropped, with a warning naming topic, field and bound (causes
    ``forward_position_controller/commands.data:<problem>``): not one value per commanded
    joint, a non-finite value, or one beyond ±:data:`COMMAND_BOUND` (no joint turns that far;
    such a value is a broken message, not a wish to move to the limit).
    clamped, with a warning naming joint, value and limit: a value beyond its joint's URDF
    limit but within the bound (a position controller's behaviour).

The joint states it hands out are finite and inside the URDF limits (:meth:`ArmSimLogic.state`
checks, and drops a state that is not, rather than publishing it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from reach_rl_ros.node_logic.inputs import MAX_ANGLE_RAD, values_problem
from reach_rl_ros.node_logic.robust import FaultLog, readable
from reach_rl_ros.robot.joint_motion import JointMotion

COMMAND_TOPIC = "forward_position_controller/commands"
COMMAND_BOUND = MAX_ANGLE_RAD
"""Largest |value| of a command (rad, or m for a prismatic joint): two turns either way."""


MAX_CLOCK_TICK_NS = 20_000_000
"""Most wall time (ns) one /clock tick turns into sim time: see :func:`sim_clock_advance`."""


def sim_clock_advance(wall_elapsed_ns: int, real_time_factor: float) -> int:
    """Sim nanoseconds for the wall time since the previous /clock tick: real_time_factor ×
    that time, but at most :data:`MAX_CLOCK_TICK_NS` of it. A simulator that was descheduled
    or stalled (a loaded machine) slows its sim time down instead of jumping it, as a physics
    simulator that cannot keep up does; a jump would look to every node like the arm standing
    still for that long, and end steps and wait for coaches that never were late in sim time."""
    return int(min(max(0, wall_elapsed_ns), MAX_CLOCK_TICK_NS) * real_time_factor)


class ArmSimLogic:
    """Commands checked into a :class:`JointMotion`, states checked out of it."""

    def __init__(self, motion: JointMotion, faults: FaultLog, now: float) -> None:
        self.motion = motion
        self.faults = faults
        self._last_step = now

    @property
    def time(self) -> float:
        """The time (s) the posture is at: the latest step's, the stamp its state gets."""
        return self._last_step

    def step(self, now: float) -> None:
        """Advance the motion to ``now`` (seconds, a monotonic clock; never backwards)."""
        self.motion.advance(max(0.0, now - self._last_step))
        self._last_step = max(now, self._last_step)

    def _drop(self, kind: str, text: str) -> None:
        names = self.motion.commanded
        self.faults.warn(f"{COMMAND_TOPIC}.data:{kind}",
                         f"dropped command on {COMMAND_TOPIC}: {text} (expected "
                         f"{len(names)} values ({', '.join(names)}), finite, within "
                         f"±{readable(COMMAND_BOUND)})")

    def on_command(self, data: Sequence[float], now: float) -> bool:
        """Set the goal from one command message; whether it was taken (clamped or not)."""
        self.step(now)
        values, problem = values_problem(data, self.motion.commanded, COMMAND_BOUND,
                                         f"±{readable(COMMAND_BOUND)}")
        if problem is not None:
            self._drop(*problem)
            return False
        clamps = self.motion.command(values)
        if clamps:
            self.faults.warn(f"{COMMAND_TOPIC}.data:limits", "command beyond the joint limits: "
                             + "; ".join(c.describe() for c in clamps))
        return True

    def state(self) -> tuple[tuple[str, ...], list[float], list[float]] | None:
        """Names, positions and velocities to publish; None (warned about) if they are not
        finite and inside the limits, which the motion model should never produce."""
        motion = self.motion
        positions, velocities = motion.positions, motion.velocities
        if not (np.isfinite(positions).all() and np.isfinite(velocities).all()
                and np.all(positions >= motion.lower) and np.all(positions <= motion.upper)):
            self.faults.warn("joint_states:invalid", f"not publishing joint_states "
                             f"{readable(positions)}: not finite or beyond the limits")
            return None
        return motion.names, positions.tolist(), velocities.tolist()

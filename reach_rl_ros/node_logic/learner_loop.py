"""The learner node's logic without ROS: the paper's trials on a robot that answers in its time.

The learner node only translates messages; everything it decides happens here, so it can be
tested (and benchmarked) without rclpy. :class:`LearnerLoop` receives measurements (the four
arm parameters in radians with the hand position of the same joint state), target poses, mode
and parameter changes, and clock ticks; it sends arm-parameter commands and trial results
through callbacks.

A trial: command the start posture and wait until the arm is there; then, per step, propose a
posture (:class:`~reach_rl_ros.learners.agent.ReachingAgent`), command it, and wait for a state that
reflects it — the arm within ``reach_tolerance_deg`` of the command and done moving: the
first state after the kinematics node's ``arm_parameter_command_reached`` echo of that
command (:meth:`LearnerLoop.on_reached`), or, without an echo, still for ``settle_time_s``
(two states within ``still_tolerance_deg`` count as still; once echoes have come,
``step_timeout_s``); so the step learned from is the
whole movement, as with an arm that jumps, not a pause at a setpoint on the way; or the arm
moved and then stood still for ``settle_time_s`` (it stopped short); or no state changed for
``step_timeout_s`` (after the command or the last motion). Stillness and the timeout are
measured in the states' own stamps (the arm's clock, never compared with the node's) and
only by states that arrived, so a late or stalled pipeline (a loaded machine, fast
simulation with the nodes in separate processes) delays a step rather than ending it early;
and an arm that has not started moving yet (the inverse kinematics, the way to the
controller) is never taken for one that stopped. An arm that did not move at all could not go
there (the kinematics node refuses postures beyond the joint limits, and its refusal echo
retries at once), so the agent retries in a random direction, as the paper does at its
constraints; otherwise the posture reached is the executed step the agent learns from.

In ``coached`` mode each step waits for the coach's step for the current state and executes it:
a ``coach_command`` stamped with a state stamp at or after the one at which the current state
first arrived (for a coach that sends no stamps: one that arrived after it did); the agent
learns from the difference to its own virtual step. No coach_command within
``coaching.coach_timeout_s``: the coach counts as missing, which is reported; a trial about to
start then learns alone (the ordinary rule), a coached trial under way ends there (its learning
is kept). After ``coaching.trials`` coached trials for a target, or when ``mode`` changes, the
learner leaves coached mode with the report's sign flip and learns alone (``mode`` becomes
learn; in target_mode field coached mode stays on, and the coach leads only targets the field
does not know the way to). With ``coaching.hand_over_below`` > 0 a coach that can lead no
further (its step that short: at its posture short of the target; or ``coaching.max_steps``
steps led without a touch) hands the trial over: the learner goes on alone in it, its coached
learning kept.

Every input is bounded before it is used (:mod:`~reach_rl_ros.node_logic.inputs`): an entry
point raises :class:`~reach_rl_ros.node_logic.inputs.InputError` (a ValueError) for a value it
does not take, and nothing else; the node warns and drops the message. :class:`LearnerTopics`
is the node's side of it without rclpy: the plain fields of each subscribed message in, frames,
names and stamps checked, hands paired with states by stamp.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reach_rl_ros.config.nodes import LearnerNodeConfig
from reach_rl_ros.learners.agent import ReachingAgent
from reach_rl_ros.learners.led_trial import coach_arrived
from reach_rl_ros.learners.posture_memory import LEAD_ARRIVED, PostureGoal, PostureMemory
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.learners.target_field import FieldLearner, TargetBox, TargetField, field_rng
from reach_rl_ros.learners.weights import target_key, weights_dir_for, weights_path
from reach_rl_ros.node_logic import inputs
from reach_rl_ros.node_logic.coach import CoachLoop
from reach_rl_ros.node_logic.robust import readable

KEPT_PHASES = ("coached", "remembered")
"""Phases whose learning an abandoned trial keeps (the coach's and the memory's leads)."""
HANDS_KEPT = 64
"""Hand poses kept to pair with parameter states of the same stamp."""
STEPS_KEPT = 512
"""Observed steps (posture and hand before and after) kept for :meth:`LearnerLoop.policy_field`."""
FIELD_ARROWS = 48
"""Most arrows :meth:`LearnerLoop.policy_field` draws (spread over the steps kept)."""
FIELD_NEIGHBOURS = 8
"""Observed steps nearest a posture whose hand displacements map its policy step to metres."""


@dataclass(frozen=True)
class ObservedStep:
    """One executed step: the posture (units) and hand (m) before and after."""

    units_from: np.ndarray
    hand_from: np.ndarray
    units_to: np.ndarray
    hand_to: np.ndarray


@dataclass
class _Command:
    radians: np.ndarray
    to_start: bool


@dataclass
class _Motion:
    """What the states since the latest command showed: whether the arm moved from where it
    was, and for how long (in the states' own time) it has stood still since."""

    start: np.ndarray | None
    """The parameters of the latest state when the command went out (None: no state yet)."""
    changed_at: float
    """Node time of the command or of the latest state that differed from the one before."""
    moved: bool = False
    echoed: bool = False
    """The kinematics node said the arm arrived at this command's goal."""
    echo_time: float | None = None
    """The stamp of the state the echo names (None: unnamed, the next state counts)."""
    arrived: bool = False
    """A state came after that echo (stamped at or after the one it names): at the goal."""
    still_since: float | None = None
    """State time of the first state of the current still run."""
    still_for: float = 0.0

    def observe(self, radians: np.ndarray, state_time: float, now: float, changed: bool,
                still_rad: float) -> None:
        if self.start is None:
            self.start = radians
        self.arrived = self.echoed and (self.echo_time is None or state_time >= self.echo_time)
        if changed:
            self.changed_at = now
        if not self.moved and np.max(np.abs(radians - self.start)) > still_rad:
            self.moved = True
        if changed or self.still_since is None:
            self.still_since, self.still_for = state_time, 0.0
        else:
            self.still_for = state_time - self.still_since


@dataclass
class _AwaitCoach:
    """Waiting for the coach's step: to begin a trial (at ``radians``/``hand``) or to go on."""

    begin: bool
    since: float
    radians: np.ndarray
    hand: np.ndarray


class LearnerLoop:
    """Trials over measurements and commands; the learner node's whole behaviour."""

    def __init__(self, config: LearnerNodeConfig, send_command: Callable[[np.ndarray], None],
                 send_trial: Callable[[TrialResult], None],
                 log: Callable[[str, str], None] | None = None,
                 mode_changed: Callable[[str], None] | None = None,
                 warn: Callable[[str, str], None] | None = None, *,
                 node_name: str = "/learner") -> None:
        """``mode_changed`` hears of the loop changing its own mode (leaving coached mode),
        so that the node's ``mode`` parameter can follow. ``warn(cause, text)`` gets the
        warnings with their cause (default: ``log("warn", text)``); ``node_name`` (fully
        qualified) gives the default weights folder (an empty ``weights_dir``)."""
        self.config = config
        self._send_command = send_command
        self._send_trial = send_trial
        self._log = log or (lambda level, text: None)
        self._warn = warn or (lambda cause, text: self._log("warn", text))
        self._mode_changed = mode_changed or (lambda mode: None)
        self.bounds = config.bounds()
        self.weights_dir = weights_dir_for(config.weights_dir, node_name)
        """The folder of the weights files (fixed at startup) and of evicted targets."""
        self.agent = ReachingAgent(config.seed, 4, config.kernels, config.action,
                                   config.learning, config.reward, config.path_limit,
                                   max_targets=config.max_targets, weights_dir=self.weights_dir,
                                   warn=lambda text: self._log("warn", text),
                                   touch_distance=config.target_radius)
        """The current target's learner (in target_mode field: the agent of its slice)."""
        self.field: FieldLearner | None = None
        """target_mode field: the field over (posture, target) every target learns on."""
        if config.target_mode == "field":
            fc = config.target_field
            box = TargetBox(np.array(fc.box_low), np.array(fc.box_high))
            start = self.bounds.to_units(np.asarray(config.start_deg, dtype=float))
            memory = PostureMemory(box.low, box.high, fc.memory_cell_m, 4, start,
                                   config.target_radius, 1.0, config.action.step_length,
                                   plan_within=self._plan_box(config))
            self.field = FieldLearner(TargetField(fc.kernel_config(config.kernels), 4, box,
                                                  field_rng(config.seed)),
                                      config.seed, touch_distance=config.target_radius,
                                      memory=memory)
        self._target_name = "default"
        self.coach_leads = True
        """Whether the coach may lead this target (in target_mode field: only where the field
        does not know the way yet, target_field.coach_below_familiarity)."""
        self.target: np.ndarray | None = None
        self.trials_for_target = 0
        self.coached_for_target = 0
        self._command: _Command | None = None
        self._latest: tuple[np.ndarray, np.ndarray, float] | None = None
        self._motion = _Motion(None, 0.0)
        self._echoes_seen = False  # the kinematics echoes arrivals: a pause is no arrival
        self._state_seen_at = -np.inf  # when the latest state's value first arrived
        self._state_seen_stamp: Any = None  # and the stamp it arrived with
        self._coach_step: np.ndarray | None = None
        self._coach_at = -np.inf
        self._coach_stamp: Any = None
        self._awaiting: _AwaitCoach | None = None
        self._memory_leads = False  # this trial is led by the memory of postures
        self._lead_retries = 0  # the agent's retries before the memory's last led step
        self._memory_ways: list[PostureGoal] = []  # where the memory leads, in turn
        self.coach_missing = 0
        """How often the coach was missing when a coached step was due."""
        self.coach_connected: bool | None = None
        """Whether anyone publishes coach_command (None: unknown, e.g. in-process)."""
        self._origin: np.ndarray | None = None  # the posture (radians) the step started from
        self.path: list[np.ndarray] = []
        """Hand positions of the running trial (for the vector-field markers)."""
        self.last_path: list[np.ndarray] = []
        self.observed: deque[ObservedStep] = deque(maxlen=STEPS_KEPT)
        """The latest executed steps of every trial (for :meth:`policy_field`)."""
        self.enabled = True
        """Whether the loop may command the arm (the node's lifecycle: active or not)."""

    # -- inputs ------------------------------------------------------------------------------
    def set_target(self, position: np.ndarray, now: float) -> None:
        """A target pose (base frame, metres): a new one starts learning for it.
        InputError for a position that is not 3 finite metres within workspace_radius_m."""
        p = inputs.position("target_pose", position, self.config.workspace_radius_m,
                            what="target position")
        key = self._target_key(p)
        if self.target is not None and key == self._target_name:
            self.target = p  # the same target, a little moved: keep going
            return
        if self.field is not None:
            aborted = self._aim_field(p)
        else:
            agent = self.agent
            if (self.target is None and agent.target == "default" and agent.trial == 0
                    and agent.targets == ["default"]):
                agent.target = key  # the first target: nothing learned to keep as "default"
            aborted = agent.switch_target(key)
        if aborted is not None:
            kept = "kept" if aborted.phase in KEPT_PHASES else "undone"
            self._log("info", f"trial {aborted.trial} abandoned for the new target ({kept})")
        self.target = p
        self._target_name = key
        self.trials_for_target = 0
        self.coached_for_target = 0
        familiarity = None if self.field is None else self._familiarity()
        self.coach_leads = self._coach_wanted(familiarity)
        if familiarity is None:
            known = f"{len(self.agent.targets)} target(s) known"
        else:
            known = (f"the field knows {familiarity:.0%} of its way from the start"
                     + ("" if self.coach_leads or self.config.mode != "coached"
                        else ": no coach for it"))
        self._log("info", f"target {key}: learning for it ({known})")
        self._check_reach(p)
        self._restart(now)

    def _aim_field(self, target: np.ndarray) -> TrialResult | None:
        """The field's agent for ``target`` becomes the learner; InputError (and nothing
        changes) for a target no kernel of the field reaches."""
        assert self.field is not None
        cfg = self.config
        try:
            aborted = self.field.aim(target, cfg.action, cfg.learning, cfg.reward,
                                     cfg.path_limit)
        except ValueError as exc:
            raise inputs.InputError("target_pose", "position.field",
                                    f"dropped target_pose {readable(target)}: {exc}") from exc
        assert self.field.agent is not None
        self.agent = self.field.agent
        return aborted

    def _coach_wanted(self, familiarity: float | None = None) -> bool:
        """Whether a coach may lead the current target: always per target; in target_mode
        field only where the field knows too little of the way (its ``familiarity`` there,
        computed if not given)."""
        if self.field is None or self.target is None:
            return True
        if familiarity is None:
            familiarity = self._familiarity()
        return familiarity < self.config.target_field.coach_below_familiarity

    def _familiarity(self) -> float:
        """The share of the field's kernels at the start posture and the current target
        that hold learning (:meth:`TargetField.familiarity`)."""
        assert self.field is not None and self.target is not None
        start = self.bounds.to_units(np.asarray(self.config.start_deg, dtype=float))
        return self.field.familiarity(self.target, start)

    @property
    def target_name(self) -> str:
        """The current target's key (its position rounded to target_resolution)."""
        return self._target_name

    def describe_learning(self) -> str:
        """What is learned, in a few words (for logs and service answers)."""
        if self.field is None:
            return (f"{len(self.agent.targets)} target(s), the current one "
                    f"{self.agent.target} after {self.agent.trial} trials")
        self.field.keep()
        field = self.field.field
        share = float(np.any(field.weights != 0.0, axis=(1, 2)).mean())
        memory = self.field.memory
        remembered = "" if memory is None else f", {memory.remembered} postures remembered"
        return (f"a field of {field.kernels.count} kernels over (posture, target), "
                f"{share:.1%} of them holding learning{remembered}")

    @property
    def targets_known(self) -> int:
        """Targets learned for (per target: in memory or evicted; field: since startup)."""
        return len(self.agent.targets) if self.field is None else self.field.aims

    def close(self) -> None:
        """Remove the files of evicted targets (per target; save first to keep them)."""
        self.agent.close()

    def _check_reach(self, target: np.ndarray) -> None:
        cfg = self.config
        if cfg.arm_reach_m <= 0:
            return
        beyond = inputs.beyond_reach(target, cfg.shoulder_position, cfg.arm_reach_m)
        if beyond > 0:
            self._warn("target_pose.reach",
                       f"target_pose {readable(target)} is unreachable: {readable(beyond)} m "
                       f"beyond the arm's reach (arm_reach_m = {readable(cfg.arm_reach_m)} m "
                       f"around shoulder_position {readable(cfg.shoulder_position)}); "
                       f"learning for it anyway")

    def set_config(self, config: LearnerNodeConfig, now: float) -> None:
        """Parameters changed at run time: the learning sections take effect at once."""
        old = self.config
        self.config = config
        agent = self.agent
        agent.action, agent.learning, agent.reward = config.action, config.learning, config.reward
        agent.limit_config = config.path_limit
        if config.max_targets != old.max_targets and self.field is None:
            agent.set_max_targets(config.max_targets)
        if config.start_deg != old.start_deg:
            self.bounds = config.bounds()
        if self.field is not None and self.field.memory is not None:
            memory = self.field.memory
            memory.reach = memory.radius = config.target_radius  # its touch: the target's
            memory.step_length = config.action.step_length
            if config.target_field.memory_plans != old.target_field.memory_plans:
                memory.set_plan_within(self._plan_box(config))
            if config.start_deg != old.start_deg:
                memory.set_reference(self.bounds.to_units(np.asarray(config.start_deg,
                                                                     dtype=float)))
        if config.mode != old.mode:
            aborted = agent.abort_trial()
            if aborted is not None:
                kept = "kept" if aborted.phase in KEPT_PHASES else "undone"
                self._log("info", f"trial {aborted.trial} abandoned ({kept}): mode is now "
                                  f"{config.mode}")
            if old.mode == "coached":
                self._leave_coaching(f"mode set to {config.mode}")
            self._restart(now)
        elif config.max_trials != old.max_trials and self._command is None:
            self._restart(now)

    def hold(self, now: float) -> None:
        """Stop commanding (the node deactivates): the arm stays at its last setpoint. A
        running trial is abandoned as for a mode change (its learning undone; a coached
        trial's kept); :meth:`release` starts trials again."""
        self.enabled = False
        aborted = self.agent.abort_trial()
        if aborted is not None:
            kept = "kept" if aborted.phase in KEPT_PHASES else "undone"
            self._log("info", f"trial {aborted.trial} abandoned ({kept}): commanding stopped")
        self._restart(now)

    def release(self, now: float) -> None:
        """Command again (the node activates): a trial starts when there is a target."""
        self.enabled = True
        self._restart(now)

    def reset(self, now: float) -> None:
        """Forget all learning (every target) and start over."""
        if self.field is not None:
            self.field.reset()
        else:
            self.agent.reset()
        self.trials_for_target = 0
        self.coached_for_target = 0
        self.coach_leads = self._coach_wanted()
        self._restart(now)

    # -- weights files -------------------------------------------------------------------------
    def weights_path(self) -> Path:
        """``weights_file`` in the weights folder; ValueError for a symlink out of it."""
        return weights_path(self.weights_dir, self.config.weights_file)

    def save_weights(self) -> Path:
        """Save every target's weights to :meth:`weights_path` (atomically); ValueError or
        OSError if it cannot be written (the previous file stays as it was)."""
        path = self.weights_path()
        if self.field is not None:
            self.field.save(path)
        else:
            self.agent.save(path)
        return path

    def load_weights(self, now: float) -> Path:
        """Replace the learning with :meth:`weights_path`'s and restart the trial. A file that
        does not check out whole raises ValueError (naming the file and the field) and changes
        nothing: a running trial goes on as if nothing had happened."""
        path = self.weights_path()
        self.load_file(path)
        self.weights_loaded(now)
        return path

    def load_file(self, path: Path) -> None:
        """Replace the learning with ``path``'s (checked whole first: on failure, ValueError
        or OSError, nothing changes); no restart (at startup, none is running)."""
        if self.field is not None:
            self.field.load(path)
        else:
            self.agent.load(path)
            self._target_name = self.agent.target

    def weights_loaded(self, now: float) -> None:
        """The agent's weights were replaced (load service): restart the trial."""
        self.trials_for_target = 0
        self.coached_for_target = 0
        self.coach_leads = self._coach_wanted()
        self._restart(now)

    def on_measurement(self, radians: np.ndarray, hand: np.ndarray, now: float,
                       stamp: Any = None) -> None:
        """A state of the arm: its four parameters and the hand of the same joint state
        (``stamp``: the state message's (sec, nanosec); None if unknown). InputError for
        parameters beyond ±4π, a hand outside the workspace, or a stamp that is no time."""
        r = inputs.angles("arm_parameter_states", radians, what="measurement parameters")
        h = inputs.position("hand_pose", hand, self.config.workspace_radius_m,
                            what="measurement hand")
        stamp = inputs.stamp("arm_parameter_states", stamp, now)
        still_rad = np.radians(self.config.still_tolerance_deg)
        changed = self._latest is None or np.max(np.abs(r - self._latest[0])) > still_rad
        if changed:
            self._state_seen_at, self._state_seen_stamp = now, stamp
        state_time = now if stamp is None else stamp[0] + stamp[1] * 1e-9
        self._motion.observe(r, state_time, now, changed, still_rad)
        self._latest = (r, h, now)
        self._decide(now)

    def on_coach_command(self, step_radians: np.ndarray, now: float, stamp: Any = None) -> None:
        """The coach's step (four parameters, radians) for the state with ``stamp`` (None: for
        the state it saw last). InputError for a step that is not 4 finite values within
        inputs.COACH_STEP_FACTOR step lengths, or a stamp that is no time."""
        step = inputs.coach_step(step_radians, self.bounds.step_to_units,
                                 self.config.action.step_length)
        stamp = inputs.stamp("coach_command", stamp, now)
        self._coach_step, self._coach_at, self._coach_stamp = step, now, stamp
        if self._awaiting is not None:
            self._serve_coached(now)

    def on_refused(self, radians: np.ndarray, now: float) -> None:
        """The kinematics refused a command (beyond the joint limits): if it is the one we wait
        for, retry at once instead of waiting for the arm to settle. InputError for anything
        but 4 finite radians within ±4π."""
        refused = inputs.angles("arm_parameter_command_refused", radians,
                                what="a refused command", field="data")
        command = self._command
        if (command is None or self._awaiting is not None or command.to_start
                or not np.array_equal(refused, command.radians)):
            return
        self._send(self._to_radians(self.agent.retry()), now, to_start=False)

    def on_reached(self, radians: np.ndarray, now: float, stamp: Any = None) -> None:
        """The kinematics node's echo: the arm is at the goal of this command, as the state
        with ``stamp`` shows (None: the next state). If it is the one we wait for, that state
        (or a later one) ends the step; one from before it, still on its way, does not.
        InputError for anything but 4 finite radians within ±4π, or a stamp that is no time."""
        reached = inputs.angles("arm_parameter_command_reached", radians,
                                what="a reached command", field="data")
        stamp = inputs.stamp("arm_parameter_command_reached", stamp, now)
        self._echoes_seen = True
        command = self._command
        if command is not None and np.array_equal(reached, command.radians):
            self._motion.echoed = True
            self._motion.echo_time = None if stamp is None else stamp[0] + stamp[1] * 1e-9

    def on_tick(self, now: float) -> None:
        """Clock tick: settling and timeouts are decided here too."""
        if self._awaiting is not None:
            self._serve_coached(now)
            return
        if self._command is None:
            return
        if self._command.to_start and self._start_overdue(now):
            self._warn("arm_parameter_states.start",
                       "the arm has not reached the start posture: commanding it again")
            self._command_start(now)
            return
        self._decide(now)

    def _start_overdue(self, now: float) -> bool:
        """Whether the start command looks lost: states show the arm away from the start
        and still for step_timeout_s of their own time (a moving arm, however slow, is on
        its way); with no state since the command, step_timeout_s of the node's clock. The
        node's clock alone would mistake a late callback (a loaded machine) for a lost
        command whenever states arrive."""
        assert self._command is not None
        cfg, motion, latest = self.config, self._motion, self._latest
        if motion.still_since is None or latest is None:
            return now - motion.changed_at > cfg.step_timeout_s
        away = np.max(np.abs(latest[0] - self._command.radians)) > np.radians(
            cfg.reach_tolerance_deg)
        return bool(away) and motion.still_for >= cfg.step_timeout_s

    @property
    def awaited(self) -> np.ndarray | None:
        """The command (radians) the loop waits for the arm to carry out, if any."""
        return None if self._command is None else self._command.radians.copy()

    # -- the trial ---------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        """Whether trials run (a target, a mode that moves, trials left)."""
        cfg = self.config
        return (self.enabled and self.target is not None and cfg.mode != "idle"
                and (cfg.max_trials == 0 or self.trials_for_target < cfg.max_trials))

    def _restart(self, now: float) -> None:
        self._command = None
        self._awaiting = None
        self._memory_leads = False
        self.path = []
        if self.active:
            self._command_start(now)

    def _command_start(self, now: float) -> None:
        start = np.radians(np.asarray(self.config.start_deg))
        self._send(start, now, to_start=True)

    def _send(self, radians: np.ndarray, now: float, to_start: bool) -> None:
        self._command = _Command(radians, to_start)
        self._motion = _Motion(None if self._latest is None else self._latest[0], now)
        self._send_command(radians.copy())

    def _decide(self, now: float) -> None:
        if self._awaiting is not None:
            self._serve_coached(now)
            return
        command, latest = self._command, self._latest
        if command is None or latest is None or self.target is None:
            return
        radians, hand, _ = latest
        cfg = self.config
        tolerance = np.radians(cfg.reach_tolerance_deg)
        motion = self._motion
        # with arrival echoes, stillness short of an echo is a pause of the stream (a busy
        # kinematics node), not a stall: only step_timeout_s of it counts as stopped
        settle = cfg.settle_time_s if not self._echoes_seen else max(cfg.settle_time_s,
                                                                       cfg.step_timeout_s)
        still = motion.still_for >= settle
        settled = motion.moved and still
        # at the start posture, an arm that was there already is as good as one that came
        reached = ((motion.arrived or settled or (command.to_start and still))
                   and bool(np.max(np.abs(radians - command.radians)) <= tolerance))
        timed_out = motion.still_for >= cfg.step_timeout_s  # the arm's time, not the node's
        if not (reached or settled or timed_out):
            return
        if command.to_start:
            if not reached:
                return  # keep waiting (on_tick re-commands after the timeout)
            self._begin_trial(radians, hand, now)
            return
        assert self._origin is not None
        moved = bool(np.max(np.abs(radians - self._origin)) > tolerance)
        if reached or moved:
            self._observe(radians, hand, now)
        else:  # stopped where it was: the posture could not be reached
            self._send(self._to_radians(self.agent.retry()), now, to_start=False)

    def _begin_trial(self, radians: np.ndarray, hand: np.ndarray, now: float) -> None:
        if self.field is not None:
            self.field.remember(self._to_units(radians), hand)
        if self._memory_knows_the_way():
            self._begin_remembered(radians, hand, now)
            return
        if self.config.mode == "coached" and self.coach_leads:
            self._awaiting = _AwaitCoach(True, now, radians, hand)
            self._serve_coached(now)
            return
        self._begin_ordinary(radians, hand, now)

    def _begin_ordinary(self, radians: np.ndarray, hand: np.ndarray, now: float) -> None:
        mode = self.config.mode
        phase = "learn" if mode == "coached" else mode
        self.agent.begin_trial(self._to_units(radians), self._distance(hand),
                               learn=phase == "learn", phase=phase)
        self.path = [hand.copy()]
        self._origin = radians
        self._send(self._to_radians(self.agent.propose()), now, to_start=False)

    def _observe(self, radians: np.ndarray, hand: np.ndarray, now: float) -> None:
        assert self.target is not None
        distance = self._distance(hand)
        units = self._to_units(radians)
        if self.field is not None:
            self.field.remember(units, hand)
        if self._origin is not None and self.path:
            self.observed.append(ObservedStep(self._to_units(self._origin), self.path[-1],
                                              units, hand.copy()))
        result = self.agent.observe(units, distance, distance <= self.config.target_radius)
        self.path.append(hand.copy())
        self._origin = radians
        if result is not None:
            self._finish(result, now)
        elif self._memory_leads:
            self._lead_from_memory(now)
        elif self.agent.coached:
            self._awaiting = _AwaitCoach(False, now, radians, hand)
            self._serve_coached(now)
        else:
            self._send(self._to_radians(self.agent.propose()), now, to_start=False)

    def _finish(self, result: TrialResult, now: float) -> None:
        self.trials_for_target += 1
        self.last_path = self.path
        self._command = None
        self._awaiting = None
        self._memory_leads = False
        if result.phase == "coached":
            self.coached_for_target += 1
        self._send_trial(result)
        cfg = self.config
        if (cfg.mode == "coached" and self.coach_leads
                and self.coached_for_target >= cfg.coaching.trials):
            self._leave_coaching(f"{self.coached_for_target} coached trials done")
            if self.field is None:
                self.config = dataclasses.replace(cfg, mode="learn")
                self._mode_changed("learn")
            else:  # the coach stays for the next target the field does not know
                self.coach_leads = False
        if not self.active and self.config.max_trials:
            self._log("info", f"{self.trials_for_target} trials done for this target "
                              "(max_trials): stopping")
        self._restart(now)

    # -- the learned field ---------------------------------------------------------------------
    def policy_field(self, arrows: int = FIELD_ARROWS) -> list[tuple[np.ndarray, np.ndarray]]:
        """The learned step drawn where the hand was: (tail, head) pairs in base_frame (m).

        The learner has no kinematics, so the arrows stand on observed postures: up to
        ``arrows`` starting postures of the steps kept (:attr:`observed`, spread evenly over
        them). At each, the policy's step is :meth:`ReachingAgent.policy_step` (eqs. 1–3 from
        the current weights; no noise, no learning, no random draw); it is mapped into the
        arm's space by the least-squares linear fit of the hand displacements of the
        :data:`FIELD_NEIGHBOURS` observed steps starting nearest that posture (units → m).
        The tail is the hand measured at the posture, the head where that fit says the
        policy's step would take it. Postures where nothing is learned (the agent would
        explore at random) get no arrow.
        """
        steps = list(self.observed)
        if not steps or arrows <= 0:
            return []
        u0 = np.array([s.units_from for s in steps])
        du = np.array([s.units_to for s in steps]) - u0
        dh = np.array([s.hand_to - s.hand_from for s in steps])
        picks = np.unique(np.linspace(0, len(steps) - 1, min(arrows, len(steps)))
                          .round().astype(int))
        policy, learned = self.agent.policy_step(u0[picks])
        field = []
        for i, step, ok in zip(picks, policy, learned, strict=True):
            if not ok:
                continue
            near = np.argsort(np.linalg.norm(u0 - u0[i], axis=1), kind="stable")
            near = near[:FIELD_NEIGHBOURS]
            fit, *_ = np.linalg.lstsq(du[near], dh[near], rcond=None)  # (dims, 3)
            tail = steps[i].hand_from
            field.append((tail.copy(), tail + step @ fit))
        return field

    # -- the memory of postures (target_mode field) -----------------------------------------------
    def _memory_knows_the_way(self) -> bool:
        """Whether the memory leads this trial: a target's first, while learning, where the
        memory holds a posture that touched it (target_field.memory_leads)."""
        field, cfg = self.field, self.config
        return (field is not None and field.memory is not None and self.target is not None
                and cfg.target_field.memory_leads and self.trials_for_target == 0
                and cfg.mode in ("learn", "coached") and field.memory.knows(self.target))

    def _plan_box(self, config: LearnerNodeConfig) -> tuple[np.ndarray, np.ndarray] | None:
        """The posture box the memory plans in (target_field.memory_plans), or None."""
        return ((self.agent.low, self.agent.high) if config.target_field.memory_plans
                else None)

    def _begin_remembered(self, radians: np.ndarray, hand: np.ndarray, now: float) -> None:
        """A trial the memory leads, as a coach leads, along its ways (the planned posture,
        then the remembered touching one): the agent learns from the difference to its own
        virtual step (coaching.coach_rule)."""
        assert self.field is not None and self.field.memory is not None
        assert self.target is not None
        self._memory_ways = self.field.memory.ways(self.target)
        self.agent.begin_trial(self._to_units(radians), self._distance(hand), learn=True,
                               phase="remembered", coach=self.config.coaching.coach_rule)
        self.path = [hand.copy()]
        self._origin = radians
        self._memory_leads = True
        self._lead_retries = self.agent.retries
        self._log("info", "the memory of postures knows a way to this target: it leads the "
                          f"first trial ({len(self._memory_ways)} posture(s) on the way)")
        self._lead_from_memory(now)

    def _lead_from_memory(self, now: float) -> None:
        """The memory's next step, or the hand-over to the learner alone in this trial where
        the arm is at the memory's last posture without a touch, refused the last led step
        toward it, or was led coaching.max_steps steps. Arrived at or refused on the way to
        an earlier posture (the planned one), the lead goes on to the next."""
        cfg, agent = self.config, self.agent
        assert self.target is not None and self._origin is not None
        units = self._to_units(self._origin)
        while True:
            way = self._memory_ways[0]
            new = np.clip(units + way.step_units(units, self.target), agent.low, agent.high)
            why = ""
            if coach_arrived(new - units, LEAD_ARRIVED * cfg.action.step_length):
                why = "arrived at its posture short of the target"
            elif agent.steps and agent.retries > self._lead_retries:
                why = "led into a posture the arm refused"
            if not why or len(self._memory_ways) == 1:
                break
            self._memory_ways = self._memory_ways[1:]
            self._lead_retries = agent.retries
            self._log("info", f"the memory {why}: it leads on to the remembered touching "
                              "posture")
        if not why and agent.steps >= cfg.coaching.max_steps:
            why = f"led {cfg.coaching.max_steps} steps (coaching.max_steps) without a touch"
        if why:
            self._memory_leads = False
            agent.release_coach(cfg.coaching.flip_at_release)
            self._log("info", f"the memory {why}: the learner goes on alone in this trial")
            self._send(self._to_radians(agent.propose()), now, to_start=False)
            return
        self._lead_retries = agent.retries
        self._send(self._to_radians(agent.propose_coached(new - units)), now, to_start=False)

    # -- coaching ------------------------------------------------------------------------------
    def _fresh_coach_step(self) -> np.ndarray | None:
        """The coach's step for the current state: one for a state message at or after the
        one the current state first came with; without stamps, one that arrived after it.

        The stamps matter: an answer for the previous state (a trial's last, or one delayed
        by a busy coach) may still be on its way when the next state arrives."""
        if self._coach_step is None:
            return None
        if self._coach_stamp is not None and self._state_seen_stamp is not None:
            fresh = self._coach_stamp >= self._state_seen_stamp
        else:
            fresh = self._coach_at >= self._state_seen_at
        return self._coach_step if fresh else None

    def _serve_coached(self, now: float) -> None:
        waiting = self._awaiting
        assert waiting is not None
        step = self._fresh_coach_step()
        if step is not None:
            self._awaiting = None
            if waiting.begin:
                cfg = self.config
                hand_over = cfg.coaching.hand_over_below > 0  # then max_steps hands over too
                self.agent.begin_trial(self._to_units(waiting.radians),
                                       self._distance(waiting.hand), learn=True,
                                       phase="coached", coach=cfg.coaching.coach_rule,
                                       step_limit=None if hand_over else cfg.coaching.max_steps)
                self.path = [waiting.hand.copy()]
                self._origin = waiting.radians
            lead = self._step_to_units(step)
            why = self._hand_over_due(lead)
            if why:
                cfg = self.config
                self.agent.release_coach(cfg.coaching.flip_at_release)
                self._log("info", f"the coach {why}: the learner goes on alone in this trial")
                self._send(self._to_radians(self.agent.propose()), now, to_start=False)
                return
            units = self.agent.propose_coached(lead)
            self._send(self._to_radians(units), now, to_start=False)
            return
        if now - waiting.since < self.config.coaching.coach_timeout_s:
            return
        self._awaiting = None
        self.coach_missing += 1
        why = {False: "no node publishes coach_command", True: "the coach did not answer",
               None: "coach missing or stale"}[self.coach_connected]
        silent = f"no coach_command for {self.config.coaching.coach_timeout_s} s ({why})"
        if waiting.begin:
            self._warn("coach_command.missing", f"{silent}: this trial learns alone")
            self._begin_ordinary(waiting.radians, waiting.hand, now)
            return
        self._warn("coach_command.missing",
                   f"{silent}: the coached trial ends here, its learning kept")
        result = self.agent.abort_trial()
        if result is not None:
            self._finish(result, now)

    def _hand_over_due(self, lead_units: np.ndarray) -> str:
        """Why the coach can lead no further (coaching.hand_over_below > 0), or "": its step
        is that short (at its posture), or it has led coaching.max_steps steps (round and
        round a joint limit, say). A step it led into the joint limits is no reason of its
        own: the arm's random retry and the coach's next step often get round them."""
        cfg = self.config
        share = cfg.coaching.hand_over_below
        if share <= 0:
            return ""
        if coach_arrived(lead_units, share * cfg.action.step_length):
            return "arrived at its posture short of the target"
        if self.agent.steps >= cfg.coaching.max_steps:
            return f"led {cfg.coaching.max_steps} steps (coaching.max_steps) without a touch"
        return ""

    def _leave_coaching(self, why: str) -> None:
        if self.config.coaching.flip_at_release:
            self.agent.flip_negative_weights()
        self._log("info", f"leaving coached mode ({why}): learning alone from now on"
                          + (" (negative weights flipped)" if self.config.coaching.flip_at_release
                             else ""))

    def _step_to_units(self, step_radians: np.ndarray) -> np.ndarray:
        return self.bounds.step_to_units(np.degrees(step_radians))

    # -- helpers -------------------------------------------------------------------------------
    def _distance(self, hand: np.ndarray) -> float:
        assert self.target is not None
        return float(np.linalg.norm(hand - self.target))

    def _to_units(self, radians: np.ndarray) -> np.ndarray:
        units = self.bounds.to_units(np.degrees(radians))
        clipped = np.clip(units, 0.0, 10000.0)
        if not np.array_equal(clipped, units):
            self._warn("arm_parameter_states.bounds",
                       f"arm parameters {readable(np.degrees(radians))}° lie outside the "
                       "learner's bounds: clipped")
        return clipped

    def _to_radians(self, units: np.ndarray) -> np.ndarray:
        return np.radians(self.bounds.to_degrees(units))

    def _target_key(self, position: np.ndarray) -> str:
        return target_key(position, self.config.target_resolution)


class LearnerTopics:
    """The learner node's subscriptions without rclpy: each message's plain fields in, checked
    (:mod:`~reach_rl_ros.node_logic.inputs`), handed to the :class:`LearnerLoop`.

    A joint state of the arm parameters is paired with the hand_pose of the same stamp
    (whichever comes first waits, the last :data:`HANDS_KEPT` hands are kept). Every method
    raises :class:`InputError` for a message it drops, and nothing else.
    """

    def __init__(self, loop: LearnerLoop) -> None:
        self.loop = loop
        self._hands: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self._pending: tuple[tuple[int, int], np.ndarray] | None = None

    def target_pose(self, frame_id: str, xyz: Sequence[float], now: float) -> None:
        inputs.frame("target_pose", frame_id, self.loop.config.base_frame)
        self.loop.set_target(xyz, now)

    def hand_pose(self, frame_id: str, xyz: Sequence[float], stamp: tuple[int, int],
                  now: float) -> None:
        inputs.frame("hand_pose", frame_id, self.loop.config.base_frame)
        hand = inputs.position("hand_pose", xyz, self.loop.config.workspace_radius_m)
        key = inputs.stamp("hand_pose", stamp, now)
        assert key is not None
        self._hands[key] = hand
        while len(self._hands) > HANDS_KEPT:
            self._hands.popitem(last=False)
        if self._pending is not None and self._pending[0] == key:
            radians = self._pending[1]
            self._pending = None
            self.loop.on_measurement(radians, hand, now, key)

    def arm_parameter_states(self, names: Sequence[str], positions: Sequence[float],
                             stamp: tuple[int, int], now: float) -> None:
        radians = inputs.parameter_state(names, positions)
        key = inputs.stamp("arm_parameter_states", stamp, now)
        assert key is not None
        hand = self._hands.get(key)
        if hand is None:
            self._pending = (key, radians)  # its hand_pose is still on the way
            return
        self.loop.on_measurement(radians, hand, now, key)

    def coach_command(self, data: Sequence[float], stamp: tuple[int, int] | None,
                      now: float) -> None:
        self.loop.on_coach_command(data, now, stamp)

    def refused(self, data: Sequence[float], now: float) -> None:
        self.loop.on_refused(data, now)

    def reached(self, data: Sequence[float], stamp: tuple[int, int] | None,
                now: float) -> None:
        self.loop.on_reached(data, now, stamp)


@runtime_checkable
class InProcessArm(Protocol):
    """What :func:`drive_in_process` drives: measurements, and commands taken or refused
    (:class:`~reach_rl_ros.node_logic.kinematics.NodeArm`: the kinematics node's logic)."""

    def measure(self) -> tuple[np.ndarray, np.ndarray]: ...

    def command(self, radians: np.ndarray) -> bool: ...


class EnvArm:
    """An environment as the in-process arm: a command is taken exactly where the
    environment can take it from the current posture (and inside the posture box), and a
    measurement is that posture with the environment's hand."""

    def __init__(self, env: object, start_radians: np.ndarray) -> None:
        self.env = env
        self.state = np.asarray(start_radians, dtype=float)
        self._to_units = env.config.to_units  # type: ignore[attr-defined]

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        units = self._to_units(np.degrees(self.state))
        return self.state, self.env.hand(units[None])[0]  # type: ignore[attr-defined]

    def command(self, radians: np.ndarray) -> bool:
        units = self._to_units(np.degrees(radians))
        inside = np.all((units >= 0.0) & (units <= 10000.0))
        origin = self._to_units(np.degrees(self.state))
        if inside and self.env.feasible(units[None], origin[None])[0]:  # type: ignore[attr-defined]
            self.state = radians
            return True
        return False


def drive_in_process(config: LearnerNodeConfig, env: object, target: np.ndarray,
                     trials: int, dt: float = 0.001, coach: CoachLoop | None = None,
                     next_targets: Sequence[np.ndarray] = (),
                     log: Callable[[str, str], None] | None = None,
                     ) -> tuple[LearnerLoop, list[TrialResult]]:
    """Run a loop of ``config`` against an ideal arm, in-process (no ROS): the reference the
    DDS loop is benchmarked against, and a test of the loop's logic.

    ``env`` is an :class:`InProcessArm`, or an :class:`~reach_rl_ros.envs.armar3.Armar3Arm`
    (or anything with its ``feasible``/``hand`` and a ``config`` with
    ``to_units``/``to_degrees``), driven as an :class:`EnvArm` from the loop's start posture:
    a command the joint limits cannot reach leaves the arm where it is and is refused, as
    the kinematics node does. ``coach`` (a :class:`~.coach.CoachLoop`, its output unused)
    sees every state right after the learner and answers it at once, as the coach node
    would a moment later. Returns the loop and its trials. ``next_targets``: after
    ``trials`` trials for a target, the next of them comes as a target_pose (``trials``
    each; the coach is told too). ``log``: the loop's log (level, text).
    """
    results: list[TrialResult] = []
    commands: list[np.ndarray] = []
    loop = LearnerLoop(config, commands.append, results.append, log=log)
    arm = (env if isinstance(env, InProcessArm)
           else EnvArm(env, np.radians(np.asarray(loop.config.start_deg, dtype=float))))
    now = 0.0
    if coach is not None:
        coach.set_target(target)

    def measure() -> np.ndarray:
        radians, hand = arm.measure()
        loop.on_measurement(radians, hand, now)
        if coach is not None:
            step = coach.on_state(radians, now)
            if step is not None:
                loop.on_coach_command(step, now)  # no stamps needed: nothing is in flight
        return radians

    targets = [np.asarray(target, dtype=float), *map(np.asarray, next_targets)]
    measure()
    loop.set_target(targets[0], now)
    aimed = 0
    while len(results) < trials * len(targets):
        if len(results) >= trials * (aimed + 1):  # the next target comes
            aimed += 1
            if coach is not None:
                coach.set_target(targets[aimed])
            loop.set_target(targets[aimed], now)
        if not commands:
            if not loop.active:
                break
            now += loop.config.settle_time_s + dt
            loop.on_tick(now)
            if coach is not None and not commands:
                measure()  # the arm's next joint state (a coach may republish for it)
            continue
        wanted = commands.pop(0)
        now += dt
        taken = arm.command(wanted)
        if not taken:  # the kinematics node's refusal echo, then its latest state again
            loop.on_refused(wanted, now)
        measured = measure()
        awaited = loop.awaited
        if (awaited is not None and np.array_equal(awaited, wanted)
                and (taken or np.array_equal(measured, wanted))):
            loop.on_reached(wanted, now)  # the kinematics node's arrival echo, then a state
            measure()
        if not commands:  # the arm stopped without reaching: let time pass
            now += loop.config.settle_time_s + dt
            measure()
    return loop, results

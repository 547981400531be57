"""A trial a coach leads as far as it can, and the learner finishes alone.

A coach that needs no learning (the natural-posture teacher) knows roughly where the arm
should go but not always how to touch: it may arrive at its posture short of the target,
meet the joint limits, or know no posture at all. :func:`led_trial` runs the report's
coaching (the coach's step executed, the learner learning from the difference to its own
virtual step) while the coach has a step to give, and from the first posture where it has
none the learner goes on in the same trial by the ordinary rule, to the touch or the
path-length limit (:meth:`~reach_rl_ros.learners.agent.ReachingAgent.release_coach`). The
steps are the agent's own (propose_coached / propose and :func:`take_step`): nothing of the
step rule is repeated here.

A lead that meets a joint limit may slide along it (``coach_lead(slides=...)``,
:func:`slide_step`) instead of stopping there, as a person guiding the arm would; and a trial
may keep the coach leading after a refused step (``led_trial(refusals=...)``): the executed
step is the teacher's smoothed with the previous one and with motor noise, so near a limit
the arm can refuse it where the teacher's own step was fine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from reach_rl_ros.config.coaching import CoachRule
from reach_rl_ros.envs.base import Environment
from reach_rl_ros.learners.agent import ReachingAgent, take_step
from reach_rl_ros.learners.batch import Feasible
from reach_rl_ros.learners.records import TrialResult

Lead = Callable[[np.ndarray], "np.ndarray | None"]
"""The coach's next step (dims,; units) from a posture (units), or None where it cannot get
further."""


class Teacher(Protocol):
    """What a coach that leads toward a target offers (the natural-posture teacher does)."""

    def knows(self, target: np.ndarray) -> bool: ...

    def step_units(self, state_units: np.ndarray, target: np.ndarray) -> np.ndarray: ...


def coach_arrived(step_units: np.ndarray, least: float) -> bool:
    """Whether a coach's step (units) is that short, below ``least`` units: the coach is at
    its posture, and if the trial goes on the learner should take over (the learner node's
    coaching.hand_over_below and generalize's coach_arrived, as shares of the step length)."""
    return float(np.linalg.norm(step_units)) < least


SLIDE_ANGLES_DEG = (20.0, 40.0, 60.0, 80.0)
"""How far :func:`slide_step` turns a refused step, least first."""


def slide_step(step: np.ndarray, state: np.ndarray, feasible: Feasible, low: np.ndarray,
               high: np.ndarray) -> np.ndarray | None:
    """Where the arm refuses ``step`` (units) from ``state``: the step of the same length,
    turned by the least of :data:`SLIDE_ANGLES_DEG` toward or away from one parameter's axis,
    that it takes (inside the box low-high), the first of those in axis order; None where
    none is taken. Its progress is cos(angle) of the step's: it moves along the limit,
    never back."""
    step, state = np.asarray(step, dtype=float), np.asarray(state, dtype=float)
    length = float(np.linalg.norm(step))
    if length == 0.0:
        return None
    direction = step / length
    axes = np.vstack([np.eye(step.size), -np.eye(step.size)])
    across = axes - np.outer(axes @ direction, direction)
    sizes = np.linalg.norm(across, axis=1)
    across = across[sizes > 1e-6] / sizes[sizes > 1e-6, None]
    origins = np.repeat(state[None], across.shape[0], axis=0)
    for angle in np.radians(SLIDE_ANGLES_DEG):
        ends = np.clip(state + length * (np.cos(angle) * direction + np.sin(angle) * across),
                       low, high)
        taken = np.asarray(feasible(ends, origins), dtype=bool)
        if taken.any():
            return ends[int(np.argmax(taken))] - state
    return None


def coach_lead(teacher: Teacher, target: np.ndarray, env: Environment,
               arrived: float, fallbacks: Sequence[Teacher] = (), slides: int = 0) -> Lead:
    """The teacher's steps toward ``target`` on ``env``, inside the posture box, and where it
    cannot get further: it knows no posture for the target, it has arrived at its posture
    (its step, inside the box, is shorter than ``arrived`` units), or the environment refuses
    the step (the arm's joint limits: the teacher would ask for it for ever). From there the
    next of ``fallbacks`` that knows the target leads on, until none can get further (a lead
    with fallbacks remembers which one leads and how often it slid: build one per trial).
    Where the environment refuses a step, the lead takes :func:`slide_step`'s in its place,
    up to ``slides`` times in the trial."""
    chain = [t for t in (teacher, *fallbacks) if t.knows(target)]
    feasible = getattr(env, "feasible", None)
    low, high = np.asarray(env.low, dtype=float), np.asarray(env.high, dtype=float)
    least = max(float(arrived), 1e-9)
    leading = slid = 0

    def step_of(current: Teacher, s: np.ndarray) -> np.ndarray | None:
        nonlocal slid
        new = np.clip(s + current.step_units(s, target), low, high)
        if coach_arrived(new - s, least):
            return None
        if feasible is not None and not feasible(new[None], s[None])[0]:
            turned = slide_step(new - s, s, feasible, low, high) if slid < slides else None
            slid += turned is not None
            return turned
        return new - s

    def lead(state: np.ndarray) -> np.ndarray | None:
        nonlocal leading
        s = np.asarray(state, dtype=float)
        while leading < len(chain):
            step = step_of(chain[leading], s)
            if step is not None or leading == len(chain) - 1:
                return step
            leading += 1
        return None

    return lead


@dataclass(frozen=True)
class LedTrial:
    """A led trial's result and how far the coach led it (steps; all of them if the coach
    touched)."""

    result: TrialResult
    coached_steps: int

    @property
    def handed_over(self) -> bool:
        """Whether the learner took over (the coach could not lead to the end)."""
        return self.coached_steps < self.result.steps


def led_trial(agent: ReachingAgent, env: Environment, lead: Lead, rule: CoachRule,
              flip_at_release: bool = True, max_coached: int | None = None,
              phase: str = "coached", refusals: int = 0) -> LedTrial:
    """One trial from the environment's start, led by ``lead`` while it has a step and then
    the agent's alone (see the module doc). The coach cannot get further either where
    ``lead`` says so or where the arm refused more than ``refusals`` of the steps it led (a
    random retry was taken instead: near a joint limit or the posture box's border the coach
    would lead into it again and again), or after ``max_coached`` steps. The agent leaves
    coaching in this trial either way, with the report's sign flip if ``flip_at_release``:
    its next trials are ordinary."""
    start = np.asarray(env.start, dtype=float)[None]
    hand, distance, _ = env.measure(start, env.hand(start))
    agent.begin_trial(start[0], float(distance[0]), phase=phase, coach=rule)
    state, coached, refused, retries = start, 0, 0, 0
    while True:
        step = None
        if (agent.coached and refused <= refusals
                and (max_coached is None or coached < max_coached)):
            step = lead(state[0])
        if step is None and agent.coached:
            agent.release_coach(flip_at_release)
        if step is None:
            proposal = agent.propose()
        else:
            retries = agent.retries
            proposal = agent.propose_coached(step)
            coached += 1
        result, state, hand = take_step(agent, env, proposal[None], state, hand)
        if result is not None:
            break
        refused += step is not None and agent.retries > retries
    if coached == result.steps and flip_at_release:  # it ended coached: leave coaching now
        agent.flip_negative_weights()
    return LedTrial(result, coached)

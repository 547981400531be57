"""Where the hand has been: a memory of postures by the place of the hand, that leads the
learner straight to a posture it has already seen touching a new target.

The field over (posture, target) reaches a never-seen target in its first trial, but on a
path about four times the shortest: its values carry the way only roughly. What the arm saw
while it learned is more exact. For every cell of a grid over the target box, the memory keeps
the posture that put the hand in that cell and lies nearest to the start posture, with that
hand. For a new target, the remembered posture nearest to the start whose hand lies within
``touch_share`` of the target radius is where the learner should go. The shortest path is a
straight line in the four parameters to the nearest touching posture, so the memory leads
the learner straight to this posture, as a coach would
(:func:`~reach_rl_ros.learners.led_trial.coach_lead`), and the learner takes over where the
memory knows nothing or where the arm arrives without touching.

A remembered posture is only the nearest *visited* one, often a step or more farther from the
start than the nearest touching posture. With ``plan_within`` (a posture box) the memory also
plans: it fits one model of how the hand moves with the posture to all its remembered
postures (:class:`HandModel`, a polynomial in the posture), steps toward the posture nearest
the start that the model's linearisation puts within ``PLAN_AIM`` of the radius of the target
(:func:`nearest_into_ball`), and linearises again there, a few dozen times, never farther
than ``PLAN_WITHIN`` step lengths from a remembered posture. It plans from the remembered
touching posture, or where none is remembered, from the remembered hand nearest the target
within ``PLAN_FROM_WITHIN`` radii. Given the arm's ``feasible`` (which postures its joint
limits let it take, each from the one before), the planned posture is the last one on the
plan that the arm can take and reach from the start on a straight line. The lead then goes
first to the planned posture and, where the arm refuses it or arrives without a touch, on to
the remembered touching posture (:meth:`PostureMemory.ways`,
:func:`~reach_rl_ros.learners.led_trial.coach_lead`'s fallbacks). Nothing more is stored: the
model is fitted from the memory when a target comes.

Memory is fixed by the box and the cell: it does not grow with the targets seen, nor with the
steps taken.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from reach_rl_ros.core.actions import step_toward
from reach_rl_ros.learners.batch import Feasible

HAND_DIMS = 3
LEAD_ARRIVED = 0.05
"""The lead has arrived at its posture (the learner takes over) when its step is shorter
than this share of the step length (generalize's coach_arrived, at its default)."""
LEAD_SLIDES = 20
"""A lead the joint limits refuse slides along them
(:func:`~reach_rl_ros.learners.led_trial.slide_step`) up to this many times in a trial: the
straight line to a remembered touching posture often crosses a limit that training's path
went around (generalize with memory_feasibility). 20 is the only count tried; LEAD_REFUSALS
3 was chosen over 1 and 0 on seeds 0-39 of ARMAR-III (docs/RESULTS.md, "The lead slides
along the joint limits")."""
LEAD_REFUSALS = 3
"""generalize's memory goes on leading after this many refused executed steps (the
teacher's step smoothed and noisy, beside a limit the plan keeps close to). The learner node
keeps its rule, a refusal at the last way hands over: the same count there reached fewer
first trials (docs/DECISIONS.md, "Reaching targets never trained on", point 14)."""
PLAN_DEGREE = 5
"""The hand model's degree in the four parameters (126 terms): on the robot arm it put the
hand at 18 of 20 held-out targets' nearest touching postures within 0.13 of the target
radius, up to 4 step lengths from any remembered posture (degree 4: median 0.20 of it;
docs/RESULTS.md, "One hand model for the whole memory")."""
PLAN_WITHIN = 6.0
"""The plan goes no farther than this many step lengths from a remembered posture: beyond
the data the model is not trusted."""
PLAN_STEP = 0.75
"""The plan moves at most this many step lengths between two linearisations."""
PLAN_ITERATIONS = 40
PLAN_AIM = 0.6
"""The plan puts the modelled hand within this share of the target radius (its margin for
the model's error and the arm's noise; the trial ends at the first touch on the way)."""
PLAN_FROM_WITHIN = 2.0
"""Where no remembered posture touches the target, the plan starts from the remembered hand
nearest it if that lies within this many target radii (else the memory knows no way)."""
# PLAN_STEP, PLAN_ITERATIONS, PLAN_AIM and PLAN_FROM_WITHIN were chosen on 6 seeds x 10
# held-out targets of ARMAR-III (docs/RESULTS.md, "The memory plans its goal posture"),
# PLAN_DEGREE and PLAN_WITHIN on seeds 0-19 ("One hand model for the whole memory").


def exponents(dims: int, degree: int) -> np.ndarray:
    """The exponents (terms, dims) of every monomial in ``dims`` variables up to ``degree``."""
    rows = [np.bincount(np.array(combo, dtype=int), minlength=dims)
            for total in range(degree + 1)
            for combo in itertools.combinations_with_replacement(range(dims), total)]
    return np.array(rows, dtype=int).reshape(-1, dims)


@dataclass(frozen=True)
class HandModel:
    """The hand (metres) as a polynomial in the posture, fitted by least squares: the
    Soechting-Flanders parameters move the hand smoothly, so one polynomial over everything
    remembered carries the hand into postures the arm never took, where a linear fit to the
    few remembered ones near them cannot."""

    centre: np.ndarray
    scale: np.ndarray
    powers: np.ndarray
    weights: np.ndarray
    """(terms, 3): each monomial's share of each hand coordinate."""

    @classmethod
    def fit(cls, postures: np.ndarray, hands: np.ndarray, degree: int) -> HandModel | None:
        """The model of the highest degree up to ``degree`` that has at least two postures
        (n, dims) per term, with their hands (n, 3); None for fewer than two per linear
        term."""
        postures, hands = np.asarray(postures, dtype=float), np.asarray(hands, dtype=float)
        dims = postures.shape[1]
        for trial in range(degree, 0, -1):
            powers = exponents(dims, trial)
            if postures.shape[0] >= 2 * powers.shape[0]:
                break
        else:
            return None
        centre = postures.mean(axis=0)
        scale = postures.std(axis=0)
        scale = np.where(scale > 0.0, scale, 1.0)
        terms = cls._terms((postures - centre) / scale, powers)
        # the normal equations: scaled postures keep them well conditioned (about 4e5 on the
        # robot arm's memory), and a 126-term system solves in a fraction of the full fit
        weights, *_ = np.linalg.lstsq(terms.T @ terms, terms.T @ hands, rcond=None)
        return cls(centre, scale, powers, weights)

    @staticmethod
    def _terms(scaled: np.ndarray, powers: np.ndarray) -> np.ndarray:
        """Each monomial of ``powers`` at each scaled posture (n, terms), from a table of
        the powers of each parameter."""
        table = scaled[:, :, None] ** np.arange(int(powers.max(initial=0)) + 1)
        terms = np.ones((scaled.shape[0], powers.shape[0]))
        for axis in range(scaled.shape[1]):
            terms *= table[:, axis, powers[:, axis]]
        return terms

    def at(self, posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(jacobian (3, dims), hand (3,)) of the model at ``posture``."""
        scaled = (np.asarray(posture, dtype=float) - self.centre) / self.scale
        hand = self._terms(scaled[None], self.powers)[0] @ self.weights
        jacobian = np.empty((self.weights.shape[1], scaled.size))
        for axis in range(scaled.size):
            lowered = self.powers.copy()
            lowered[:, axis] = np.maximum(lowered[:, axis] - 1, 0)
            slope = self.powers[:, axis] * self._terms(scaled[None], lowered)[0]
            jacobian[:, axis] = slope @ self.weights / self.scale[axis]
        return jacobian, hand


def nearest_into_ball(jacobian: np.ndarray, offset: np.ndarray, toward: np.ndarray,
                      radius: float) -> np.ndarray:
    """The change x nearest ``toward`` with ``‖jacobian·x − offset‖ ≤ radius``: where the
    linear model moves the hand from ``offset`` short of its goal to within ``radius`` of it.
    On the boundary x = (I + λJᵀJ)⁻¹(toward + λJᵀ·offset); λ is found by bisection."""
    if np.linalg.norm(jacobian @ toward - offset) <= radius:
        return np.asarray(toward, dtype=float)
    gram = jacobian.T @ jacobian
    eye = np.eye(gram.shape[0])

    def change(weight: float) -> np.ndarray:
        return np.linalg.solve(eye + weight * gram, toward + weight * (jacobian.T @ offset))

    low, high = 0.0, 1.0
    while np.linalg.norm(jacobian @ change(high) - offset) > radius and high < 1e12:
        high *= 4.0
    for _ in range(50):
        middle = 0.5 * high if low == 0.0 else float(np.sqrt(low * high))
        if np.linalg.norm(jacobian @ change(middle) - offset) > radius:
            low = middle
        else:
            high = middle
    return change(high)


@dataclass(frozen=True)
class PostureGoal:
    """A :class:`~reach_rl_ros.learners.led_trial.Teacher` straight to one posture (the
    memory's goal for one target)."""

    posture: np.ndarray
    step_length: float

    def knows(self, _target: np.ndarray) -> bool:
        return True

    def step_units(self, state_units: np.ndarray, _target: np.ndarray) -> np.ndarray:
        return step_toward(np.asarray(state_units, dtype=float), self.posture,
                           self.step_length)


class PostureMemory:
    """The visited posture nearest to ``reference`` for each cell of the hand's place, and the
    ways (:class:`PostureGoal` teachers) that lead from the start to a new target."""

    def __init__(self, low: np.ndarray, high: np.ndarray, cell: float, dims: int,
                 reference: np.ndarray, radius: float, touch_share: float,
                 step_length: float, *,
                 plan_within: tuple[np.ndarray, np.ndarray] | None = None,
                 feasible: Feasible | None = None) -> None:
        """A memory over the box ``low``-``high`` of hands (metres; a field's target box) in
        cells of ``cell`` metres, for postures of ``dims`` parameters, nearest to
        ``reference`` (the start posture) counting. ``plan_within``: the posture box (low,
        high) a planned posture must lie in; None: the memory does not plan, it leads to the
        remembered touching posture only. ``feasible(postures, origins)``: which postures
        the arm can take, each from its origin (an environment's ``feasible``: ARMAR-III's
        joint limits), which the plan then keeps to; None: the plan does not know the joint
        limits (the lead meets them as the arm refuses)."""
        if not (np.isfinite(cell) and cell > 0.0):
            raise ValueError(f"a memory cell must be a positive length, got {cell}")
        if not 0.0 < touch_share <= 1.0:
            raise ValueError(f"touch_share must be in (0, 1], got {touch_share}")
        self.low = np.asarray(low, dtype=float).reshape(HAND_DIMS)
        high = np.asarray(high, dtype=float).reshape(HAND_DIMS)
        if not (np.isfinite(self.low).all() and np.isfinite(high).all()
                and np.all(high > self.low)):
            raise ValueError(f"a memory box needs 3 finite low < high values, got {low}, {high}")
        self.cell = float(cell)
        self.shape = tuple(int(n) for n in np.ceil((high - self.low) / cell).astype(int))
        reference = np.asarray(reference, dtype=float).reshape(dims)
        self.reference = reference
        self.reach = float(radius) * float(touch_share)
        """How near the target a remembered hand must be to count as touching it (metres)."""
        self.radius = float(radius)
        self.step_length = float(step_length)
        self.plan_within: tuple[np.ndarray, np.ndarray] | None = None
        self.feasible = feasible
        self._model: tuple[HandModel | None] | None = None  # fitted since the last change
        self.set_plan_within(plan_within)
        cells = int(np.prod(self.shape))
        self.postures = np.zeros((cells, dims))
        self.hands = np.zeros((cells, HAND_DIMS))
        self.distances = np.full(cells, np.inf)
        """Each cell's posture's distance to ``reference`` (inf: nothing remembered yet)."""
        self._ways: tuple[bytes, list[PostureGoal]] | None = None

    @property
    def memory_bytes(self) -> int:
        return int(self.postures.nbytes + self.hands.nbytes + self.distances.nbytes)

    @property
    def remembered(self) -> int:
        """Cells that hold a posture."""
        return int(np.count_nonzero(np.isfinite(self.distances)))

    def _cells(self, hands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell ids of hands (n, 3), and which lie inside the box."""
        index = np.floor((hands - self.low) / self.cell).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.array(self.shape)), axis=1)
        flat = np.ravel_multi_index(tuple(np.clip(index, 0, np.array(self.shape) - 1).T),
                                    self.shape)
        return flat, inside

    def observe(self, postures: np.ndarray, hands: np.ndarray) -> None:
        """Remember postures (n, dims) with their hands (n, 3) where they are nearer the
        reference than what their cells hold (hands outside the box are not kept)."""
        postures = np.atleast_2d(np.asarray(postures, dtype=float))
        hands = np.atleast_2d(np.asarray(hands, dtype=float))
        flat, inside = self._cells(hands)
        distance = np.linalg.norm(postures - self.reference, axis=1)
        for row in np.flatnonzero(inside & np.isfinite(distance)):
            cell = flat[row]
            if distance[row] < self.distances[cell]:
                self.distances[cell] = distance[row]
                self.postures[cell] = postures[row]
                self.hands[cell] = hands[row]
        self._ways = self._model = None

    def touching(self, target: np.ndarray) -> np.ndarray | None:
        """The remembered posture nearest the reference whose hand lies within ``reach`` of
        ``target``; None if the memory holds none."""
        target = np.asarray(target, dtype=float).reshape(HAND_DIMS)
        low = np.floor((target - self.reach - self.low) / self.cell).astype(int)
        high = np.floor((target + self.reach - self.low) / self.cell).astype(int)
        low, high = np.maximum(low, 0), np.minimum(high, np.array(self.shape) - 1)
        if np.any(high < low):
            return None
        axes = [np.arange(a, b + 1) for a, b in zip(low, high)]
        cells = np.ravel_multi_index(tuple(g.ravel() for g in np.meshgrid(*axes,
                                                                          indexing="ij")),
                                     self.shape)
        known = cells[np.isfinite(self.distances[cells])]
        near = known[np.linalg.norm(self.hands[known] - target, axis=1) <= self.reach]
        if not near.size:
            return None
        return self.postures[near[np.argmin(self.distances[near])]].copy()

    def set_reference(self, reference: np.ndarray) -> None:
        """Count nearness from another posture (the start moved); the postures kept stay."""
        self.reference = np.asarray(reference, dtype=float).reshape(self.reference.shape)
        held = np.isfinite(self.distances)
        self.distances[held] = np.linalg.norm(self.postures[held] - self.reference, axis=1)
        self._ways = None

    def clear(self) -> None:
        """Forget every posture."""
        self.distances[:] = np.inf
        self._ways = self._model = None

    def rows(self) -> np.ndarray:
        """What the memory holds, one row per cell holding a posture: (cell id, posture,
        hand), float64 (how a field file stores it)."""
        cells = np.flatnonzero(np.isfinite(self.distances))
        return np.column_stack([cells.astype(float), self.postures[cells], self.hands[cells]])

    def set_rows(self, rows: np.ndarray) -> None:
        """Replace what the memory holds with :meth:`rows` of a memory of the same box and
        cell; ValueError (and nothing changes) for rows that are not such."""
        rows = np.asarray(rows, dtype=float)
        dims = self.postures.shape[1]
        if rows.ndim != 2 or rows.shape[1] != 1 + dims + HAND_DIMS:
            raise ValueError(f"memory rows must be (n, {1 + dims + HAND_DIMS}), got "
                             f"{rows.shape}")
        if not np.isfinite(rows).all():
            raise ValueError("memory rows must be finite")
        cells = rows[:, 0]
        count = self.distances.size
        if (np.any(cells != np.round(cells)) or np.any(cells < 0) or np.any(cells >= count)
                or np.unique(cells).size != cells.size):
            raise ValueError(f"memory rows name cells that are not distinct ids in 0..{count - 1}")
        postures, hands = rows[:, 1:1 + dims], rows[:, 1 + dims:]
        ids, inside = self._cells(hands)
        if not inside.all() or np.any(ids != cells.astype(np.int64)):
            raise ValueError("memory rows hold hands outside the cells they name")
        self.clear()
        at = cells.astype(np.int64)
        self.postures[at] = postures
        self.hands[at] = hands
        self.distances[at] = np.linalg.norm(postures - self.reference, axis=1)

    def set_plan_within(self, box: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Plan within this posture box (low, high) from now on; None: do not plan."""
        dims = self.reference.shape[0]
        self.plan_within = (None if box is None else
                            (np.asarray(box[0], dtype=float).reshape(dims),
                             np.asarray(box[1], dtype=float).reshape(dims)))
        self._ways = None

    # -- the ways to a new target ----------------------------------------------------------
    def set_feasible(self, feasible: Feasible | None) -> None:
        """Plan with this check of postures from now on (None: without one)."""
        self.feasible = feasible
        self._ways = None

    def hand_model(self) -> HandModel | None:
        """The :class:`HandModel` of everything remembered (refitted after a change), or
        None while the memory holds too few postures for one."""
        if self._model is None:
            held = np.isfinite(self.distances)
            self._model = (HandModel.fit(self.postures[held], self.hands[held], PLAN_DEGREE),)
        return self._model[0]

    def planned(self, target: np.ndarray) -> np.ndarray | None:
        """The posture nearest the reference that the hand model puts within ``PLAN_AIM`` of
        the radius of ``target`` (see the module doc), or None where the memory does not
        plan, knows no posture to plan from, has no model, or (with ``feasible``) the arm
        can take no posture of the plan on a straight line from the reference."""
        if self.plan_within is None:
            return None
        target = np.asarray(target, dtype=float).reshape(HAND_DIMS)
        held = np.isfinite(self.distances)
        postures, hands = self.postures[held], self.hands[held]
        posture = self.touching(target)
        if posture is None:
            if not postures.shape[0]:
                return None
            gap = np.linalg.norm(hands - target, axis=1)
            if gap.min() > PLAN_FROM_WITHIN * self.radius:
                return None
            posture = postures[np.argmin(gap)].copy()
        model = self.hand_model()
        if model is None:
            return None
        low, high = self.plan_within
        plan = []
        for _ in range(PLAN_ITERATIONS):
            jacobian, hand = model.at(posture)
            change = nearest_into_ball(jacobian, target - hand, self.reference - posture,
                                       PLAN_AIM * self.radius)
            length = float(np.linalg.norm(change))
            if length > PLAN_STEP * self.step_length:
                change *= PLAN_STEP * self.step_length / length
            moved = np.clip(posture + change, low, high)
            if np.min(np.linalg.norm(postures - moved, axis=1)) > PLAN_WITHIN * self.step_length:
                break
            plan.append(moved)
            if np.linalg.norm(moved - posture) < 1e-3 * self.step_length:
                break
            posture = moved
        if self.feasible is None:
            return plan[-1] if plan else None
        return next((p for p in reversed(plan) if self._reachable(p)), None)

    def _reachable(self, posture: np.ndarray) -> bool:
        """Whether ``feasible`` lets the arm go from the reference to ``posture`` on a
        straight line, checked every step length, each posture from the one before."""
        assert self.feasible is not None
        count = max(1, int(np.ceil(np.linalg.norm(posture - self.reference)
                                   / self.step_length)))
        line = self.reference + np.outer(np.arange(count + 1) / count,
                                         posture - self.reference)
        return bool(np.all(self.feasible(line[1:], line[:-1])))

    def ways(self, target: np.ndarray) -> list[PostureGoal]:
        """The lead to ``target``: first to the planned posture (if any), then, where the arm
        refuses it or arrives there without a touch, to the remembered touching posture (if
        any); empty where the memory knows no way."""
        key = np.append(np.asarray(target, dtype=float),
                        [self.step_length, self.radius, self.reach]).tobytes()
        if self._ways is None or self._ways[0] != key:
            goals = [self.planned(target), self.touching(target)]
            self._ways = (key, [PostureGoal(goal, self.step_length)
                                for goal in goals if goal is not None])
        return list(self._ways[1])

    def knows(self, target: np.ndarray) -> bool:
        """Whether the memory knows a way to ``target``."""
        return bool(self.ways(target))

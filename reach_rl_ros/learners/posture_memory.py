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
plans: from the remembered postures near a posture it fits how the hand moves with the posture
(an affine model, :func:`local_hand_model`), steps toward the posture nearest the start that
this model puts within ``PLAN_AIM`` of the radius of the target (:func:`nearest_into_ball`),
and fits again there, a few dozen times. It plans from the remembered touching posture, or
where none is remembered, from the remembered hand nearest the target within
``PLAN_FROM_WITHIN`` radii. The lead then goes first to the planned posture and, where the arm
refuses it or arrives without a touch, on to the remembered touching posture
(:meth:`PostureMemory.ways`, :func:`~reach_rl_ros.learners.led_trial.coach_lead`'s
fallbacks). Nothing more is stored: the model is fitted from the memory when a target comes.

Memory is fixed by the box and the cell: it does not grow with the targets seen, nor with the
steps taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach_rl_ros.core.actions import step_toward

HAND_DIMS = 3
LEAD_ARRIVED = 0.05
"""The lead has arrived at its posture (the learner takes over) when its step is shorter
than this share of the step length (generalize's coach_arrived, at its default)."""
PLAN_NEIGHBOURHOOD = 3.0
"""The hand model at a posture is fitted to the remembered postures within this many step
lengths of it (Gaussian weights of half that width)."""
PLAN_LEAST_POSTURES = 8
"""Fewer remembered postures than this in the neighbourhood: no model there (the plan stops)."""
PLAN_STEP = 0.75
"""The plan moves at most this many step lengths between two fits (where the model holds)."""
PLAN_ITERATIONS = 40
PLAN_AIM = 0.6
"""The plan puts the modelled hand within this share of the target radius (its margin for
the model's error and the arm's noise; the trial ends at the first touch on the way)."""
PLAN_FROM_WITHIN = 2.0
"""Where no remembered posture touches the target, the plan starts from the remembered hand
nearest it if that lies within this many target radii (else the memory knows no way)."""
# The seven settings above were chosen on 6 seeds x 10 held-out targets of ARMAR-III
# (docs/RESULTS.md, "The memory plans its goal posture").


def local_hand_model(postures: np.ndarray, hands: np.ndarray, at: np.ndarray,
                     neighbourhood: float, least: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The affine map from a posture change at ``at`` to the hand, fitted by weighted least
    squares to the ``postures`` (n, dims) within ``neighbourhood`` of ``at`` and their
    ``hands`` (n, 3): (jacobian (3, dims), hand at ``at``), or None with fewer than ``least``
    postures there."""
    distance = np.linalg.norm(postures - at, axis=1)
    near = distance <= neighbourhood
    if np.count_nonzero(near) < max(least, postures.shape[1] + 1):
        return None
    weight = np.sqrt(np.exp(-0.5 * (distance[near] / (0.5 * neighbourhood)) ** 2))[:, None]
    design = np.column_stack([postures[near] - at, np.ones(np.count_nonzero(near))])
    fitted, *_ = np.linalg.lstsq(design * weight, hands[near] * weight, rcond=None)
    return fitted[:-1].T, fitted[-1]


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
                 plan_within: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """A memory over the box ``low``-``high`` of hands (metres; a field's target box) in
        cells of ``cell`` metres, for postures of ``dims`` parameters, nearest to
        ``reference`` (the start posture) counting. ``plan_within``: the posture box (low,
        high) a planned posture must lie in; None: the memory does not plan, it leads to the
        remembered touching posture only."""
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
        self._ways = None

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
        self._ways = None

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
    def planned(self, target: np.ndarray) -> np.ndarray | None:
        """The posture nearest the reference that the hand models fitted to the memory put
        within ``PLAN_AIM`` of the radius of ``target`` (see the module doc), or None where
        the memory does not plan, knows no posture to plan from, or has no model there."""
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
        low, high = self.plan_within
        neighbourhood = PLAN_NEIGHBOURHOOD * self.step_length
        planned = False
        for _ in range(PLAN_ITERATIONS):
            model = local_hand_model(postures, hands, posture, neighbourhood,
                                     PLAN_LEAST_POSTURES)
            if model is None:
                break
            jacobian, hand = model
            change = nearest_into_ball(jacobian, target - hand, self.reference - posture,
                                       PLAN_AIM * self.radius)
            length = float(np.linalg.norm(change))
            if length > PLAN_STEP * self.step_length:
                change *= PLAN_STEP * self.step_length / length
            moved = np.clip(posture + change, low, high)
            planned = True
            if np.linalg.norm(moved - posture) < 1e-3 * self.step_length:
                posture = moved
                break
            posture = moved
        return posture if planned else None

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

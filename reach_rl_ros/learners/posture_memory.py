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

Memory is fixed by the box and the cell: it does not grow with the targets seen, nor with the
steps taken.
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.core.actions import step_toward

HAND_DIMS = 3
LEAD_ARRIVED = 0.05
"""The lead has arrived at its posture (the learner takes over) when its step is shorter
than this share of the step length (generalize's coach_arrived, at its default)."""


class PostureMemory:
    """The visited posture nearest to ``reference`` for each cell of the hand's place, and the
    :class:`~reach_rl_ros.learners.led_trial.Teacher` that leads straight to a remembered
    touching posture."""

    def __init__(self, low: np.ndarray, high: np.ndarray, cell: float, dims: int,
                 reference: np.ndarray, radius: float, touch_share: float,
                 step_length: float) -> None:
        """A memory over the box ``low``-``high`` of hands (metres; a field's target box) in
        cells of ``cell`` metres, for postures of ``dims`` parameters, nearest to
        ``reference`` (the start posture) counting."""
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
        self.step_length = float(step_length)
        cells = int(np.prod(self.shape))
        self.postures = np.zeros((cells, dims))
        self.hands = np.zeros((cells, HAND_DIMS))
        self.distances = np.full(cells, np.inf)
        """Each cell's posture's distance to ``reference`` (inf: nothing remembered yet)."""
        self._goal: tuple[bytes, np.ndarray | None] | None = None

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
        self._goal = None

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
        self._goal = None

    def clear(self) -> None:
        """Forget every posture."""
        self.distances[:] = np.inf
        self._goal = None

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

    # -- led_trial.Teacher ----------------------------------------------------------------
    def _goal_for(self, target: np.ndarray) -> np.ndarray | None:
        key = np.asarray(target, dtype=float).tobytes()
        if self._goal is None or self._goal[0] != key:
            self._goal = (key, self.touching(target))
        return self._goal[1]

    def knows(self, target: np.ndarray) -> bool:
        """Whether a remembered posture touches ``target``."""
        return self._goal_for(target) is not None

    def step_units(self, state_units: np.ndarray, target: np.ndarray) -> np.ndarray:
        """One step (units) straight toward the remembered touching posture (a zero step
        where there is none: the lead then hands over)."""
        goal = self._goal_for(target)
        state = np.asarray(state_units, dtype=float)
        if goal is None:
            return np.zeros_like(state)
        return step_toward(state, goal, self.step_length)

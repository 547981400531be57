"""What a trial leaves behind: per-learner arrays for a batch, one result for a single trial."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np


@dataclass
class TrialRecords:
    """Per learner and trial: steps taken, reached or not, the limit in force, the return
    (sum of the scalar step rewards, without the constraint punishment), retries, learning."""

    steps: np.ndarray
    reached: np.ndarray
    path_limit: np.ndarray
    returns: np.ndarray
    retries: np.ndarray
    learned: np.ndarray
    paths: dict[int, np.ndarray] = field(default_factory=dict)
    """Postures visited in each trial of the traced learner (trial → (steps + 1, dims))."""

    @classmethod
    def empty(cls, learners: int, trials: int, learn: np.ndarray) -> TrialRecords:
        """Zeroed records for ``learners`` × ``trials``, with the learn flag of every trial."""
        return cls(steps=np.zeros((learners, trials), dtype=np.int64),
                   reached=np.zeros((learners, trials), dtype=bool),
                   path_limit=np.zeros((learners, trials), dtype=np.int64),
                   returns=np.zeros((learners, trials)),
                   retries=np.zeros((learners, trials), dtype=np.int64),
                   learned=np.tile(learn, (learners, 1)))


@dataclass(frozen=True)
class TrialResult:
    """What the learner node publishes per trial (``learner/trial_result``)."""

    trial: int
    phase: str
    steps: int
    reached: bool
    path_limit: int
    retries: int
    returns: float

    def to_json(self) -> str:
        data = dataclasses.asdict(self)
        data["return"] = data.pop("returns")
        return json.dumps(data)

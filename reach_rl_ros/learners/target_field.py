"""A field over posture and target: what is learned for some targets carries to others.

The paper's learner has receptive fields over the four arm parameters and learns one target;
for a new target the package starts from zero (weights per target, :class:`ReachingAgent`).
Here the kernels live in the space of (the arm parameters, the target's three coordinates).
For one target, the kernels that reach it form an ordinary posture layout
(:func:`~reach_rl_ros.core.kernels.slice_layout`), which an ordinary :class:`ReachingAgent`
learns with, step for step the paper's rule; its learning goes back into the field, where a
nearby target's slice shares many of the same kernels. The memory is the field's, set by its
kernel count, however many targets it has seen.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reach_rl_ros.config import (
    ActionConfig,
    KernelConfig,
    LearningConfig,
    PathLimitConfig,
    RewardConfig,
)
from reach_rl_ros.core.kernels import KernelLayout, slice_layout
from reach_rl_ros.learners.agent import ReachingAgent
from reach_rl_ros.learners.posture_memory import PostureMemory
from reach_rl_ros.learners.records import TrialResult
from reach_rl_ros.learners.weights import (
    FLOAT,
    open_checked,
    read_member,
    write_array_member,
    write_atomically,
)

TARGET_DIMS = 3
"""A target is a point in the base frame (metres)."""
FIELD_SCHEMA = "reach_rl_ros.target_field/2"
FIELD_SCHEMA_BEFORE_MEMORY = "reach_rl_ros.target_field/1"
"""The schema before the posture memory: such a file loads, with the memory left empty."""
FIELD_MEMBERS = ("meta.npy", "centers.npy", "radii.npy", "weights.npy")
MEMORY_MEMBER = "memory.npy"
"""The posture memory's rows (:meth:`PostureMemory.rows`), in files of a field that has one."""
FIELD_LAYOUT_KEY = 8
"""Spawn key of a seed's stream for the field's layout."""


def field_rng(seed: int) -> np.random.Generator:
    """The stream a field's layout is drawn from for ``seed`` (the learner node's)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(FIELD_LAYOUT_KEY,)))


@dataclass(frozen=True)
class TargetBox:
    """Where targets may be (metres, per axis), mapped onto the field's [0, space_size]³."""

    low: np.ndarray
    high: np.ndarray

    def __post_init__(self) -> None:
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        if low.shape != (TARGET_DIMS,) or high.shape != (TARGET_DIMS,) or not (
                np.isfinite(low).all() and np.isfinite(high).all() and np.all(high > low)):
            raise ValueError(f"a target box needs 3 finite low < high values, got {low}, {high}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def to_units(self, target: np.ndarray, space_size: float) -> np.ndarray:
        """Kernel units of a target (outside the box it lies outside the cube, where fewer
        kernels reach: such a target is learned, but with less help from the others)."""
        t = np.asarray(target, dtype=float).reshape(TARGET_DIMS)
        return (t - self.low) / (self.high - self.low) * space_size


@dataclass
class SlicedAgent:
    """A :class:`ReachingAgent` over one target's slice, and which kernels of the field it has."""

    agent: ReachingAgent
    ids: np.ndarray


class TargetField:
    """Kernels over (posture, target) and their weights; an agent per target from its slice."""

    def __init__(self, kernels: KernelConfig, dims: int, box: TargetBox,
                 rng: np.random.Generator) -> None:
        self.kernels = kernels
        self.dims = dims
        self.box = box
        self.layout = KernelLayout.sample(kernels, dims + TARGET_DIMS, rng)
        self.weights = np.zeros((kernels.count, dims, 2))
        """θ of every kernel, as :meth:`ReachingAgent.weights` lays out one learner's."""

    @property
    def memory_bytes(self) -> int:
        """The field's arrays: centres, radii and weights (fixed by the kernel count)."""
        return int(self.layout.centers.nbytes + self.layout.radii.nbytes + self.weights.nbytes)

    def agent_for(self, target: np.ndarray, seed: int | tuple[int, ...], action: ActionConfig,
                  learning: LearningConfig, reward: RewardConfig, path_limit: PathLimitConfig,
                  low: np.ndarray | None, high: np.ndarray | None,
                  touch_distance: float | None = None, engine: str = "numpy") -> SlicedAgent:
        """An agent for ``target`` (metres) that starts from what the field holds there
        (``engine``: see :func:`~reach_rl_ros.learners.agent.agent_engine`).
        ValueError if no kernel of the field reaches the target."""
        units = self.box.to_units(target, self.kernels.space_size)
        layout, ids = slice_layout(self.layout, units)
        if ids.size == 0:
            raise ValueError(f"no kernel of the field reaches target {np.asarray(target)} "
                             f"(units {units}): it is far outside the target box")
        agent = ReachingAgent(seed, self.dims, self.kernels, action, learning, reward,
                              path_limit, low, high, touch_distance=touch_distance,
                              layout=layout, engine=engine)  # the slice's kernel count
        agent.q.set_learner_weights(0, self.weights[ids])
        return SlicedAgent(agent, ids)

    def keep(self, sliced: SlicedAgent) -> None:
        """Write the agent's committed learning back into the field (a trial under way, or
        one undone, leaves nothing)."""
        self.weights[sliced.ids] = sliced.agent.q.committed_weights(0)

    def familiarity(self, target: np.ndarray, at: np.ndarray | None = None) -> float:
        """The share of the kernels reaching ``target`` that hold learning (from the targets
        learned so far); with ``at`` (a posture, units) only of those active there. 0 for a
        target far from every one learned. What the learner node asks, at the start posture,
        before it lets a coach lead (the coach leads where the field does not know the way
        from the start yet). 0 where no kernel reaches the target (or the posture)."""
        units = self.box.to_units(target, self.kernels.space_size)
        layout, ids = slice_layout(self.layout, units)
        if at is not None:
            offset = layout.centers - np.asarray(at, dtype=float).reshape(1, self.dims)
            ids = ids[np.einsum("kd,kd->k", offset, offset) <= layout.radii**2]
        if ids.size == 0:
            return 0.0
        return float(np.any(self.weights[ids] != 0.0, axis=(1, 2)).mean())

    def clear(self) -> None:
        """Forget all learning (the layout stays)."""
        self.weights[:] = 0.0

    # -- files ---------------------------------------------------------------------------------
    def _meta(self, memory: PostureMemory | None = None) -> dict:
        return {"schema": FIELD_SCHEMA, "dims": self.dims, "target_dims": TARGET_DIMS,
                "kernels": dataclasses.asdict(self.kernels),
                "box_low": self.box.low.tolist(), "box_high": self.box.high.tolist(),
                "memory": None if memory is None else {"cell": memory.cell,
                                                       "shape": list(memory.shape)}}

    def save(self, path: str | Path, memory: PostureMemory | None = None) -> None:
        """Write the field (layout, box and weights), and ``memory`` if given, atomically to
        an .npz (never pickle)."""
        text = json.dumps(self._meta(memory))

        def members(archive: zipfile.ZipFile) -> None:
            write_array_member(archive, "meta.npy", np.array(text))
            write_array_member(archive, "centers.npy", self.layout.centers)
            write_array_member(archive, "radii.npy", self.layout.radii)
            write_array_member(archive, "weights.npy", self.weights)
            if memory is not None:
                write_array_member(archive, MEMORY_MEMBER, memory.rows())

        write_atomically(Path(path), members)

    def load(self, path: str | Path, memory: PostureMemory | None = None) -> None:
        """Replace the weights (and ``memory``'s postures) with a file written by
        :meth:`save` for this very field (the same kernels, layout and box: the same seed and
        configuration; a memory of the same cells). The file is checked whole first;
        ValueError naming the file and what differs, and nothing changes. A file of the
        schema before the memory loads too, the memory then empty."""
        source = Path(path).expanduser()
        if not source.is_file():
            raise ValueError(f"no weights file at {source}")
        with open_checked(source, FIELD_MEMBERS, "target-field weights file",
                          optional=(MEMORY_MEMBER,)) as (archive, meta):
            schema = meta.get("schema") if isinstance(meta, dict) else None
            if schema not in (FIELD_SCHEMA, FIELD_SCHEMA_BEFORE_MEMORY):
                raise ValueError(f"{source} is not a target-field weights file: its schema "
                                 f"is {schema!r:.80}, expected {FIELD_SCHEMA!r} (a "
                                 "per-target learner's file is for target_mode per_target)")
            expected = self._meta(memory)
            if schema == FIELD_SCHEMA_BEFORE_MEMORY:
                expected = {**expected, "schema": schema}
                del expected["memory"]
            if meta != expected:
                differ = sorted(k for k in set(meta) | set(expected)
                                if meta.get(k) != expected.get(k))
                raise ValueError(f"{source}: meta: {', '.join(differ)} differ from this "
                                 "field's (another schema, kernel configuration, box or "
                                 "memory cell)")
            count, dims = self.layout.count, self.dims + TARGET_DIMS
            centers = read_member(source, archive, "centers.npy", (count, dims), "float")
            radii = read_member(source, archive, "radii.npy", (count,), "float")
            if not (np.array_equal(centers, self.layout.centers)
                    and np.array_equal(radii, self.layout.radii)):
                raise ValueError(f"{source}: centers/radii: its kernel layout differs "
                                 "from this field's (another seed)")
            weights = read_member(source, archive, "weights.npy", self.weights.shape,
                                  "float")
            rows = (read_member(source, archive, MEMORY_MEMBER, None, "float")
                    if MEMORY_MEMBER in archive.namelist() else None)
        if memory is not None:
            if rows is None:
                memory.clear()
            else:
                try:
                    memory.set_rows(rows)  # checked before anything changes
                except ValueError as exc:
                    raise ValueError(f"{source}: memory: {exc}") from exc
        self.weights[:] = weights.astype(FLOAT, copy=False)


class FieldLearner:
    """Learning for whatever target comes, on one :class:`TargetField`: an agent for the
    current target's slice, its learning written back into the field when the target
    changes or the learning is saved. The learner node's ``target_mode: field``."""

    def __init__(self, field: TargetField, seed: int, low: np.ndarray | None = None,
                 high: np.ndarray | None = None, touch_distance: float | None = None,
                 memory: PostureMemory | None = None) -> None:
        self.field = field
        self.memory = memory
        """Where the hand has been (saved and loaded with the field), if kept."""
        self.seed = seed
        self.low, self.high = low, high
        self.touch_distance = touch_distance
        self.sliced: SlicedAgent | None = None
        self.aims = 0
        """Targets aimed at so far: each slice agent's random stream is (seed, aims)."""

    def aim(self, target: np.ndarray, action: ActionConfig, learning: LearningConfig,
            reward: RewardConfig, path_limit: PathLimitConfig) -> TrialResult | None:
        """Learn for ``target`` (metres) from here on: a running trial is abandoned (undone,
        kept if coached) and everything learned goes into the field first, so the new
        target's slice starts from it. ValueError (and nothing changes) if no kernel of the
        field reaches ``target``."""
        units = self.field.box.to_units(target, self.field.kernels.space_size)
        if not slice_layout(self.field.layout, units)[1].size:
            raise ValueError(f"no kernel of the field reaches target {np.asarray(target)}: "
                             "it is far outside the field's target box")
        aborted = None if self.sliced is None else self.sliced.agent.abort_trial()
        self.keep()
        self.sliced = self.field.agent_for(target, (self.seed, self.aims), action, learning,
                                           reward, path_limit, self.low, self.high,
                                           self.touch_distance)
        self.aims += 1
        return aborted

    @property
    def agent(self) -> ReachingAgent | None:
        """The current target's agent (None before the first target)."""
        return None if self.sliced is None else self.sliced.agent

    def keep(self) -> None:
        """Write the current agent's finished trials into the field."""
        if self.sliced is not None:
            self.field.keep(self.sliced)

    def familiarity(self, target: np.ndarray, at: np.ndarray | None = None) -> float:
        """:meth:`TargetField.familiarity`, with the current agent's trials in the field."""
        self.keep()
        return self.field.familiarity(target, at)

    def remember(self, posture: np.ndarray, hand: np.ndarray) -> None:
        """A posture reached (units) and its hand (metres), for the memory (if kept)."""
        if self.memory is not None:
            self.memory.observe(np.asarray(posture, dtype=float)[None],
                                np.asarray(hand, dtype=float)[None])

    def reset(self) -> None:
        """Forget everything, for every target; the current target starts again from zero."""
        if self.sliced is not None:
            self.sliced.agent.reset()
        self.field.clear()
        if self.memory is not None:
            self.memory.clear()

    def save(self, path: str | Path) -> None:
        self.keep()
        self.field.save(path, self.memory)

    def load(self, path: str | Path) -> None:
        """The field's weights (and memory) from ``path`` (checked first: on failure nothing
        changes); the current target's agent, if any, restarts from them."""
        self.field.load(path, self.memory)
        if self.sliced is not None:
            agent = self.sliced.agent
            agent.abort_trial()
            agent.q.set_learner_weights(0, self.field.weights[self.sliced.ids])

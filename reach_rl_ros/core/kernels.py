"""Binary spherical receptive fields and a grid index that finds the active ones quickly.

A kernel k fires (Φᵏ(s) = 1) when ‖s − cᵏ‖ ≤ rᵏ. Testing all 10 000 kernels on every step is
what the paper's description suggests and what :func:`brute_force_active` does; the
:class:`GridIndex` instead splits the cube into cells and keeps, per cell, the kernels whose
sphere touches that cell, filled lazily the first time a cell is visited. The distance test on
the candidates is the same expression as the brute force, so both give the same set exactly.

The index serves a *batch* of independent learners (one kernel layout each) at once: kernel
ids are global (``learner * count + k``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reach_rl_ros.config import KernelConfig


@dataclass(frozen=True)
class KernelLayout:
    """Centres and radii of one learner's kernels, in kernel-space units."""

    centers: np.ndarray  # (count, dims)
    radii: np.ndarray  # (count,)

    @classmethod
    def sample(cls, config: KernelConfig, dims: int, rng: np.random.Generator) -> KernelLayout:
        """Uniform centres in the cube, diameters uniform in [diameter_min, diameter_max]."""
        centers = rng.uniform(0.0, config.space_size, size=(config.count, dims))
        diameters = rng.uniform(config.diameter_min, config.diameter_max, size=config.count)
        return cls(centers=centers, radii=diameters / 2.0)

    @property
    def count(self) -> int:
        return int(self.radii.shape[0])

    @property
    def dims(self) -> int:
        return int(self.centers.shape[1])


def slice_layout(layout: KernelLayout, fixed: np.ndarray) -> tuple[KernelLayout, np.ndarray]:
    """The kernels that fire anywhere on the slice where the layout's last ``len(fixed)``
    coordinates equal ``fixed``, as a layout over the other coordinates, and their ids.

    A ball ‖x − c‖ ≤ r meets that slice in the ball of radius √(r² − ‖fixed − c_fixed‖²)
    around c's free part, so on the slice Φ is exactly this smaller layout's (up to rounding):
    a field over (posture, target) is, for one target, a posture field of the usual kind that
    the grid index serves at the usual cost, whatever the kernel count of the whole field.
    """
    fixed = np.asarray(fixed, dtype=float).reshape(-1)
    free = layout.dims - fixed.size
    if fixed.size < 1 or free < 1:
        raise ValueError(f"a slice fixes 1 to {layout.dims - 1} of the layout's {layout.dims} "
                         f"coordinates, got {fixed.size}")
    offset = layout.centers[:, free:] - fixed
    remaining = layout.radii**2 - np.einsum("kd,kd->k", offset, offset)
    ids = np.flatnonzero(remaining > 0.0)
    return KernelLayout(centers=layout.centers[ids, :free].copy(),
                        radii=np.sqrt(remaining[ids])), ids


_FUSED_MAX = 32768
"""Above this many candidates per axis, squared_distances loops over axes (less memory)."""


def squared_distances(centers: np.ndarray, states: np.ndarray) -> np.ndarray:
    """‖s − c‖² for candidate centres laid out (..., dims, m) and states (..., dims).

    Both the index and the brute force call this one function, summing the axes in one fixed
    order, so their float results, and hence their active sets, are identical to the last bit.
    """
    dims = centers.shape[-2]
    if centers.size <= _FUSED_MAX * dims:
        # Small inputs (the grid's candidates): all axes in one call, as call overhead
        # dominates; the same per-element arithmetic and summation order as the loop below.
        diff = centers - states[..., :, None]
        diff *= diff
        total = diff[..., 0, :].copy()
        for d in range(1, dims):
            total += diff[..., d, :]
        return total
    diff = centers[..., 0, :] - states[..., 0, None]
    total = diff * diff
    for d in range(1, dims):
        diff = centers[..., d, :] - states[..., d, None]
        total += diff * diff
    return total


def brute_force_active(layout: KernelLayout, states: np.ndarray) -> np.ndarray:
    """Boolean (n, count) activity of every kernel for states (n, dims): the reference."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    d2 = squared_distances(layout.centers.T, states)
    return d2 <= layout.radii**2


def measure_coverage(layout: KernelLayout, space_size: float, samples: int,
                     rng: np.random.Generator, margin: float = 0.0) -> dict[str, float]:
    """Active-kernel counts at uniformly drawn states (optionally ``margin`` away from borders)."""
    counts = []
    for start in range(0, samples, 256):
        n = min(256, samples - start)
        states = rng.uniform(margin, space_size - margin, size=(n, layout.dims))
        counts.append(brute_force_active(layout, states).sum(axis=1))
    c = np.concatenate(counts)
    return {
        "mean": float(c.mean()),
        "sd": float(c.std()),
        "min": int(c.min()),
        "max": int(c.max()),
        "fraction_uncovered": float(np.mean(c == 0)),
    }


class GridIndex:
    """Active-set lookup for a batch of learners, each with its own kernel layout.

    Two grids of the same cell size serve it: kernel *centres* are bucketed by cell once, and a
    cell's candidate list (every kernel whose sphere touches the cell box) is assembled from
    the buckets around it the first time any learner visits that cell.
    """

    def __init__(self, layouts: list[KernelLayout], config: KernelConfig,
                 initial_slots: int = 0) -> None:
        if not layouts:
            raise ValueError("GridIndex needs at least one layout")
        self.dims = layouts[0].dims
        self.count = layouts[0].count
        if any(lay.count != self.count or lay.dims != self.dims for lay in layouts):
            raise ValueError("all layouts of a batch must have the same kernel count and dims")
        self.n_learners = len(layouts)
        self.space_size = config.space_size
        self.cell_size = config.cell_size
        self.cells_per_axis = int(np.ceil(config.space_size / config.cell_size))
        self.n_cells = self.cells_per_axis**self.dims
        self._centers = np.concatenate([lay.centers for lay in layouts])  # (B·K, dims)
        self._radii2 = np.concatenate([lay.radii**2 for lay in layouts])
        self._strides = self.cells_per_axis ** np.arange(self.dims - 1, -1, -1)
        # Centre buckets to search around a cell: floor(r/h) + 1 also covers a radius that is an
        # exact multiple of the cell size (a state one ulp below a cell boundary).
        reach = int(np.floor(max(float(lay.radii.max()) for lay in layouts) / self.cell_size)) + 1
        span = np.arange(-reach, reach + 1)
        self._offsets = np.stack(np.meshgrid(*([span] * self.dims), indexing="ij"),
                                 axis=-1).reshape(-1, self.dims)
        learner_of = np.repeat(np.arange(self.n_learners), self.count)
        keys = learner_of * self.n_cells + self.cell_of(self._centers)
        self._bucket_members = np.argsort(keys, kind="stable")
        self._bucket_start = np.concatenate(
            [[0], np.cumsum(np.bincount(keys, minlength=self.n_learners * self.n_cells))])
        self._slots = initial_slots if initial_slots > 0 else self._expected_slots(config)
        self._filled = np.zeros((self.n_learners, self.n_cells), dtype=bool)
        # Zero-initialised buffers are mapped lazily by the OS: only visited cells cost memory.
        self._geometry = np.zeros((self.n_learners, self.n_cells, self.dims + 1, self._slots))
        self._ids = np.zeros((self.n_learners, self.n_cells, self._slots), dtype=np.int64)
        self._flat_views()

    def _flat_views(self) -> None:
        """Views keyed by ``learner · n_cells + cell``: one flat ``take`` per lookup is much
        cheaper than two-axis fancy indexing on the small batches of a run's tail."""
        self._filled_flat = self._filled.reshape(-1)
        self._geometry_flat = self._geometry.reshape(-1, self.dims + 1, self._slots)
        self._ids_flat = self._ids.reshape(-1)

    def _expected_slots(self, config: KernelConfig) -> int:
        """Slots per cell: the mean candidate count (Steiner formula) plus a wide margin."""
        h = config.cell_size
        r = float(np.sqrt(self._radii2).mean())
        if self.dims == 4:
            volume = (h**4 + 8 * r * h**3 + 6 * np.pi * r**2 * h**2
                      + 16 / 3 * np.pi * r**3 * h + np.pi**2 / 2 * r**4)
        elif self.dims == 2:
            volume = h**2 + 4 * r * h + np.pi * r**2
        else:
            volume = (h + 2 * r) ** self.dims
        mean = self.count * volume / config.space_size**self.dims
        return int(mean + 8 * np.sqrt(mean) + 8)

    def cell_of(self, states: np.ndarray) -> np.ndarray:
        idx = np.floor(states / self.cell_size).astype(np.int64)
        np.maximum(idx, 0, out=idx)  # np.clip's Python wrapper costs more than these two
        np.minimum(idx, self.cells_per_axis - 1, out=idx)
        return idx @ self._strides

    def _fill(self, learners: np.ndarray, cells: np.ndarray) -> None:
        """Assemble the candidate lists of (learner, cell) pairs not seen before, all at once."""
        dims, h = self.dims, self.cell_size
        coords = (cells[:, None] // self._strides[None, :]) % self.cells_per_axis
        around = coords[:, None, :] + self._offsets[None, :, :]
        inside = np.all((around >= 0) & (around < self.cells_per_axis), axis=2)
        pair, which = np.nonzero(inside)
        keys = learners[pair] * self.n_cells + around[pair, which] @ self._strides
        first = self._bucket_start[keys]
        length = self._bucket_start[keys + 1] - first
        pair = np.repeat(pair, length)
        position = np.arange(pair.size) - np.repeat(np.cumsum(length) - length, length)
        kernel = self._bucket_members[np.repeat(first, length) + position]
        middle = (coords[pair] + 0.5) * h
        gap = np.maximum(np.abs(self._centers[kernel] - middle) - 0.5 * h, 0.0)
        box_d2 = np.einsum("kd,kd->k", gap, gap)
        # A hair of slack so that rounding never drops a kernel touching the cell.
        member = box_d2 <= self._radii2[kernel] * (1 + 1e-9) + 1e-6
        pair, kernel = pair[member], kernel[member]
        # Ascending kernel id within each cell: Q sums then run in one canonical order, so a
        # run does not depend on the cell size (nor differ from a brute-force lookup).
        order = np.lexsort((kernel, pair))
        pair, kernel = pair[order], kernel[order]
        counts = np.bincount(pair, minlength=cells.size)
        if counts.max(initial=0) > self._slots:
            self._grow(int(counts.max()) + 16)
        rank = np.arange(pair.size) - np.repeat(np.cumsum(counts) - counts, counts)
        b, c = learners[pair], cells[pair]
        for d in range(dims):
            self._geometry[b, c, d, rank] = self._centers[kernel, d]
        # Stored as the next float above r², so that "d² < stored" is exactly "d² ≤ r²" and
        # the zero-initialised padding (stored 0) can never fire.
        self._geometry[b, c, dims, rank] = np.nextafter(self._radii2[kernel], np.inf)
        self._ids[b, c, rank] = kernel
        self._filled[learners, cells] = True

    def _grow(self, slots: int) -> None:
        geometry = np.zeros((self.n_learners, self.n_cells, self.dims + 1, slots))
        ids = np.zeros((self.n_learners, self.n_cells, slots), dtype=np.int64)
        b, c = np.nonzero(self._filled)
        geometry[b, c, :, : self._slots] = self._geometry[b, c]
        ids[b, c, : self._slots] = self._ids[b, c]
        self._geometry, self._ids, self._slots = geometry, ids, slots
        self._flat_views()

    def active(self, learners: np.ndarray, states: np.ndarray) -> ActiveSet:
        """The kernels active at one state per learner (``learners`` must not repeat)."""
        cells = self.cell_of(states)
        keys = learners * self.n_cells + cells
        filled = self._filled_flat.take(keys)
        if np.count_nonzero(filled) < filled.size:
            missing = ~filled
            self._fill(learners[missing], cells[missing])
        geometry = self._geometry_flat.take(keys, axis=0)
        d2 = squared_distances(geometry[:, : self.dims], states)
        rows, slots = np.nonzero(d2 < geometry[:, self.dims])
        ids = self._ids_flat.take(keys.take(rows) * self._slots + slots)
        return ActiveSet(rows=rows, ids=ids, counts=np.bincount(rows, minlength=len(learners)))

    def active_ids(self, learner: int, state: np.ndarray) -> np.ndarray:
        """Sorted kernel indices (local to the learner) active at one state."""
        found = self.active(np.array([learner]), np.asarray(state, dtype=float)[None, :])
        return np.sort(found.ids - learner * self.count)


class BruteForceIndex:
    """The reference lookup: every kernel of the learner is tested on every call.

    Same interface and the same ascending-id order as :class:`GridIndex`, so a whole run with
    either index is identical; it is the baseline the benchmarks compare against.
    """

    def __init__(self, layouts: list[KernelLayout], config: KernelConfig) -> None:
        self.dims = layouts[0].dims
        self.count = layouts[0].count
        self.n_learners = len(layouts)
        self._centers_t = np.stack([lay.centers.T for lay in layouts])  # (B, dims, K)
        self._radii2 = np.stack([lay.radii**2 for lay in layouts])

    def active(self, learners: np.ndarray, states: np.ndarray) -> ActiveSet:
        d2 = squared_distances(self._centers_t[learners], states)
        rows, kernels = np.nonzero(d2 <= self._radii2[learners])
        ids = learners[rows] * self.count + kernels
        return ActiveSet(rows=rows, ids=ids, counts=np.bincount(rows, minlength=len(learners)))

    def active_ids(self, learner: int, state: np.ndarray) -> np.ndarray:
        found = self.active(np.array([learner]), np.asarray(state, dtype=float)[None, :])
        return np.sort(found.ids - learner * self.count)


class GaussianIndex:
    """Probabilistic kernels (the report's eq. 1): kernel k fires with probability
    p_k = min(1, A·exp(−δ_k²/2σ²)), drawn afresh on every call from the learner's own stream.

    Every kernel is tested (the report's arena has 500); draws are one uniform number per
    kernel per call, so a learner's activations depend only on its own seed.
    """

    def __init__(self, layouts: list[KernelLayout], config: KernelConfig,
                 rngs: list[np.random.Generator]) -> None:
        if len(rngs) != len(layouts):
            raise ValueError("GaussianIndex needs one random stream per layout")
        self.dims = layouts[0].dims
        self.count = layouts[0].count
        self.n_learners = len(layouts)
        self._centers_t = np.stack([lay.centers.T for lay in layouts])  # (B, dims, K)
        self._rngs = rngs
        self._inv_two_sigma2 = 1.0 / (2.0 * config.sigma**2)
        self._amplitude = config.amplitude

    def probabilities(self, learners: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Firing probabilities (n, K) of every kernel at one state per learner."""
        d2 = squared_distances(self._centers_t[learners], states)
        return np.minimum(1.0, self._amplitude * np.exp(-d2 * self._inv_two_sigma2))

    def active(self, learners: np.ndarray, states: np.ndarray) -> ActiveSet:
        p = self.probabilities(learners, states)
        draws = np.stack([self._rngs[b].random(self.count) for b in learners.tolist()])
        rows, kernels = np.nonzero(draws < p)
        ids = learners[rows] * self.count + kernels
        return ActiveSet(rows=rows, ids=ids, counts=np.bincount(rows, minlength=len(learners)))

    def active_ids(self, learner: int, state: np.ndarray) -> np.ndarray:
        found = self.active(np.array([learner]), np.asarray(state, dtype=float)[None, :])
        return np.sort(found.ids - learner * self.count)


def learner_streams(seed: int | tuple[int, ...]
                    ) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """A learner's three random streams from its seed: kernel layout, steps, activation.

    spawn(3)'s first two children equal spawn(2)'s, so binary runs (which use the first two
    only) are unchanged by the third, which gaussian kernels draw their firing from.
    """
    layout_seq, step_seq, fire_seq = np.random.SeedSequence(seed).spawn(3)
    return (np.random.default_rng(layout_seq), np.random.default_rng(step_seq),
            np.random.default_rng(fire_seq))


def make_index(layouts: list[KernelLayout], config: KernelConfig,
               rngs: list[np.random.Generator] | None = None
               ) -> GridIndex | BruteForceIndex | GaussianIndex:
    """The active-set lookup the config asks for (``rngs``: one stream per layout, used by
    the gaussian activation only)."""
    if config.activation == "gaussian":
        if rngs is None:
            raise ValueError("gaussian kernels need a random stream per learner")
        return GaussianIndex(layouts, config, rngs)
    if config.index == "brute_force":
        return BruteForceIndex(layouts, config)
    return GridIndex(layouts, config)


@dataclass(frozen=True)
class ActiveSet:
    """Active kernels of n states as flat pairs: row (which state, ascending) and kernel id."""

    rows: np.ndarray
    ids: np.ndarray
    counts: np.ndarray

    @property
    def starts(self) -> np.ndarray:
        return np.cumsum(self.counts) - self.counts

    def select(self, keep: np.ndarray) -> ActiveSet:
        """The active sets of the rows where ``keep`` is true, renumbered."""
        new_row = np.cumsum(keep) - 1
        chosen = keep[self.rows]
        return ActiveSet(rows=new_row[self.rows[chosen]], ids=self.ids[chosen],
                         counts=self.counts[keep])

    @staticmethod
    def merge(parts: list[tuple[np.ndarray, ActiveSet]], n: int) -> ActiveSet:
        """Combine sets computed for disjoint row subsets (given as row-index arrays)."""
        if not parts:
            empty = np.zeros(0, dtype=np.int64)
            return ActiveSet(rows=empty, ids=empty, counts=np.zeros(n, dtype=np.int64))
        rows = np.concatenate([where[part.rows] for where, part in parts])
        ids = np.concatenate([part.ids for _, part in parts])
        order = np.argsort(rows, kind="stable")
        rows, ids = rows[order], ids[order]
        return ActiveSet(rows=rows, ids=ids, counts=np.bincount(rows, minlength=n))

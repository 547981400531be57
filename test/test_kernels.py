"""core.kernels: the grid index against the brute force, coverage, ActiveSet plumbing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reach_rl_ros.config import KernelConfig
from reach_rl_ros.core.kernels import (
    ActiveSet,
    GridIndex,
    KernelLayout,
    brute_force_active,
    measure_coverage,
    slice_layout,
    squared_distances,
)

# --------------------------------------------------------------------------- random layouts


@st.composite
def index_cases(draw, max_learners: int = 1):
    """A batch of random layouts on one KernelConfig, and the states to probe them with.

    Centres and radii are integers (the space is 10000 or 1000 units), so a state at
    centre ± r along an axis, or at centre + (3r/5, 4r/5, 0, …), is at distance exactly r
    in floating point; some centres are snapped onto cell boundaries and the cube's faces.
    """
    dims = draw(st.sampled_from([2, 4]))
    space = draw(st.sampled_from([10000.0, 1000.0]))
    count = draw(st.integers(50, 400))
    low_fraction = 1 / 64 if dims == 2 else 1 / 8
    fraction = draw(st.one_of(
        st.sampled_from([low_fraction, 0.125, 0.2, 0.3, 1 / 3, 0.45, 0.5, 0.7, 1.0]),
        st.floats(low_fraction, 1.0)))
    cell = max(space / 64, min(space, fraction * space))
    if dims == 2:
        r_lo, r_hi = draw(st.sampled_from([(0.01, 0.05), (0.02, 0.12), (0.05, 0.2)]))
    else:
        r_lo, r_hi = draw(st.sampled_from([(0.05, 0.15), (0.1, 0.25), (0.15, 0.35)]))
    # A radius that is an exact multiple of the cell size is the edge case of the search reach.
    exact_multiple = draw(st.booleans())
    config = KernelConfig(count=count, diameter_min=2 * r_lo * space,
                          diameter_max=2 * r_hi * space, space_size=space, cell_size=cell)
    n_learners = draw(st.integers(1, max_learners))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    layouts = []
    for _ in range(n_learners):
        centers = np.round(rng.uniform(0.0, space, size=(count, dims)))
        radii = np.round(rng.uniform(r_lo * space, r_hi * space, size=count) / 5) * 5
        radii = np.maximum(radii, 5.0)
        snap = rng.random(count) < 0.2
        grid = np.floor(centers / cell) * cell  # cell boundaries (not integers in general)
        centers[snap] = grid[snap]
        faces = rng.random((count, dims)) < 0.05
        centers[faces] = rng.choice([0.0, space], size=int(faces.sum()))
        if exact_multiple:
            pick = rng.random(count) < 0.3
            radii[pick] = cell * rng.integers(1, 3, size=int(pick.sum()))
        layouts.append(KernelLayout(centers=centers, radii=radii))
    initial_slots = draw(st.sampled_from([0, 0, 1, 3]))
    return config, layouts, initial_slots, rng


def probe_states(layout: KernelLayout, config: KernelConfig, rng: np.random.Generator,
                 n_random: int = 12) -> tuple[np.ndarray, list[tuple[np.ndarray, int]]]:
    """Random states, cube corners/faces, cell corners, and states exactly r from a centre."""
    space, cell, dims = config.space_size, config.cell_size, layout.dims
    states = [rng.uniform(0.0, space, size=(n_random, dims))]
    corners = rng.choice([0.0, space], size=(4, dims))
    states.append(corners)
    faces = rng.uniform(0.0, space, size=(4, dims))
    faces[np.arange(4), rng.integers(0, dims, 4)] = rng.choice([0.0, space], size=4)
    states.append(faces)
    cells = min(int(space // cell), 64)
    states.append(rng.integers(0, cells + 1, size=(4, dims)) * cell)
    on_sphere: list[tuple[np.ndarray, int]] = []
    for k in rng.choice(layout.count, size=min(8, layout.count), replace=False):
        c, r = layout.centers[k], layout.radii[k]
        offsets = []
        for axis in range(dims):
            for sign in (1.0, -1.0):
                e = np.zeros(dims)
                e[axis] = sign * r
                offsets.append(e)
        pyth = np.zeros(dims)
        pyth[0], pyth[1] = 0.6 * r, 0.8 * r
        offsets.append(pyth)
        for e in offsets:
            s = c + e
            if np.all(s >= 0.0) and np.all(s <= space):
                on_sphere.append((s, int(k)))
    return np.concatenate(states), on_sphere


def exact_distance2(center: np.ndarray, state: np.ndarray) -> float:
    return float(sum((float(a) - float(b)) ** 2 for a, b in zip(center, state, strict=True)))


@given(index_cases())
def test_active_ids_equal_brute_force(case):
    config, layouts, initial_slots, rng = case
    layout = layouts[0]
    index = GridIndex(layouts, config, initial_slots=initial_slots)
    states, on_sphere = probe_states(layout, config, rng)
    for state in list(states) + [s for s, _ in on_sphere]:
        expected = np.flatnonzero(brute_force_active(layout, state)[0])
        got = index.active_ids(0, state)
        np.testing.assert_array_equal(got, expected)
    for state, k in on_sphere:
        # Integers: the distance is exactly r when the offset is exactly representable.
        if exact_distance2(layout.centers[k], state) == float(layout.radii[k]) ** 2:
            assert brute_force_active(layout, state)[0, k], "a state at distance r is inside"
            assert k in index.active_ids(0, state)


@given(index_cases(max_learners=3))
def test_batched_active_equals_brute_force_per_learner(case):
    config, layouts, initial_slots, rng = case
    index = GridIndex(layouts, config, initial_slots=initial_slots)
    n = len(layouts)
    pools = [probe_states(lay, config, rng, n_random=6) for lay in layouts]
    pools = [np.concatenate([s, np.array([p for p, _ in on]).reshape(-1, lay.dims)])
             for (s, on), lay in zip(pools, layouts, strict=True)]
    for _ in range(6):
        learners = rng.permutation(n)[: rng.integers(1, n + 1)]
        states = np.stack([pools[b][rng.integers(0, len(pools[b]))] for b in learners])
        found = index.active(learners, states)
        assert found.counts.shape == (learners.size,)
        assert np.all(np.diff(found.rows) >= 0), "rows must be ascending"
        for row, b in enumerate(learners):
            mine = found.ids[found.rows == row]
            expected = np.flatnonzero(brute_force_active(layouts[b], states[row])[0])
            # Same set, and in ascending id order (the canonical summation order of eq. 1).
            np.testing.assert_array_equal(mine, b * config.count + expected)
            assert found.counts[row] == expected.size
        np.testing.assert_array_equal(found.starts, np.cumsum(found.counts) - found.counts)


def test_exact_boundary_hand_case_2d_radius_equal_to_cell():
    # r equals the cell size and the centre sits on a cell corner: the boundary points lie
    # exactly on other cell boundaries, the tightest case for the neighbour search reach.
    config = KernelConfig(count=2, diameter_min=4000.0, diameter_max=4000.0,
                          space_size=10000.0, cell_size=2000.0)
    layout = KernelLayout(centers=np.array([[4000.0, 6000.0], [10000.0, 0.0]]),
                          radii=np.array([2000.0, 2000.0]))
    index = GridIndex([layout], config)
    on = [(2000.0, 6000.0), (6000.0, 6000.0), (4000.0, 4000.0), (4000.0, 8000.0),
          (5200.0, 7600.0), (8000.0, 0.0), (10000.0, 2000.0)]
    off = [(1999.999, 6000.0), (6000.001, 6000.0), (8000.0, 0.001), (0.0, 0.0)]
    for s in on:
        expected = [0] if s[0] < 7000 else [1]
        assert list(index.active_ids(0, np.array(s))) == expected, s
        assert list(np.flatnonzero(brute_force_active(layout, np.array(s))[0])) == expected
    for s in off:
        assert index.active_ids(0, np.array(s)).size == 0, s


def test_grid_index_rejects_bad_batches():
    cfg = KernelConfig(count=10, space_size=10000.0)
    rng = np.random.default_rng(0)
    a = KernelLayout.sample(cfg, 4, rng)
    b = KernelLayout.sample(KernelConfig(count=11), 4, rng)
    with pytest.raises(ValueError):
        GridIndex([], cfg)
    with pytest.raises(ValueError):
        GridIndex([a, b], cfg)


def test_layout_sample_respects_config():
    cfg = KernelConfig(count=3000, diameter_min=1000.0, diameter_max=2000.0)
    layout = KernelLayout.sample(cfg, 4, np.random.default_rng(1))
    assert layout.centers.shape == (3000, 4) and layout.count == 3000 and layout.dims == 4
    assert layout.centers.min() >= 0.0 and layout.centers.max() < cfg.space_size
    assert layout.radii.min() >= 500.0 and layout.radii.max() <= 1000.0
    # Uniform: the mean radius is near the middle, the centres fill the cube evenly.
    assert layout.radii.mean() == pytest.approx(750.0, rel=0.02)
    assert layout.centers.mean() == pytest.approx(5000.0, rel=0.02)


def test_squared_distances_matches_direct_formula():
    rng = np.random.default_rng(2)
    centers = rng.uniform(0, 10, size=(7, 3))
    states = rng.uniform(0, 10, size=(5, 3))
    d2 = squared_distances(centers.T, states)
    expected = ((states[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    np.testing.assert_allclose(d2, expected, rtol=1e-12)


# ------------------------------------------------------------------------------- coverage


def _expected_interior_coverage(cfg: KernelConfig) -> float:
    """N · E[volume of a 4-ball with r ~ U[dmin/2, dmax/2]] / L⁴ (no border losses)."""
    a, b = cfg.diameter_min / 2, cfg.diameter_max / 2
    mean_r4 = (b**5 - a**5) / (5 * (b - a))
    return cfg.count * math.pi**2 / 2 * mean_r4 / cfg.space_size**4


@pytest.mark.parametrize("seed", [0, 1])
def test_default_coverage_matches_the_paper(seed):
    cfg = KernelConfig()
    layout = KernelLayout.sample(cfg, 4, np.random.default_rng(seed))
    interior = measure_coverage(layout, cfg.space_size, 4000, np.random.default_rng(10 + seed),
                                margin=1700.0)
    whole = measure_coverage(layout, cfg.space_size, 4000, np.random.default_rng(20 + seed))
    # Measured (seeds 0–2, 4000 samples): interior 12.7–13.4, whole cube 10.86–10.99, against
    # an analytic interior value of 13.17 and the paper's "about 10–12".
    assert _expected_interior_coverage(cfg) == pytest.approx(13.17, abs=0.01)
    assert 12.0 <= interior["mean"] <= 14.5
    assert interior["mean"] == pytest.approx(_expected_interior_coverage(cfg), abs=0.8)
    assert 10.0 <= whole["mean"] <= 12.0
    assert whole["mean"] < interior["mean"] - 1.0, "states near the faces see fewer kernels"
    assert interior["fraction_uncovered"] < 0.002
    assert 0.0 <= whole["fraction_uncovered"] < 0.01
    assert whole["min"] <= interior["min"] and whole["max"] >= whole["mean"]


def test_measure_coverage_hand_layout():
    # One kernel covering the whole 2-D square, one covering nothing inside the margin.
    layout = KernelLayout(centers=np.array([[50.0, 50.0], [0.0, 0.0]]),
                          radii=np.array([100.0, 5.0]))
    cov = measure_coverage(layout, 100.0, 300, np.random.default_rng(0), margin=10.0)
    assert cov == {"mean": 1.0, "sd": 0.0, "min": 1, "max": 1, "fraction_uncovered": 0.0}
    layout = KernelLayout(centers=np.array([[0.0, 0.0]]), radii=np.array([50.0]))
    cov = measure_coverage(layout, 100.0, 4000, np.random.default_rng(0))
    assert cov["mean"] == pytest.approx(math.pi / 4 * 0.25, abs=0.02)
    assert cov["fraction_uncovered"] == pytest.approx(1 - cov["mean"])


# ------------------------------------------------------------------------------ ActiveSet


def _set(rows, ids, counts) -> ActiveSet:
    return ActiveSet(rows=np.array(rows, dtype=np.int64), ids=np.array(ids, dtype=np.int64),
                     counts=np.array(counts, dtype=np.int64))


def test_select_keeps_per_row_order_and_renumbers():
    a = _set([0, 0, 1, 1, 1, 3], [5, 2, 9, 1, 7, 4], [2, 3, 0, 1])
    assert list(a.starts) == [0, 2, 5, 5]
    s = a.select(np.array([True, False, True, True]))
    assert list(s.rows) == [0, 0, 2]
    assert list(s.ids) == [5, 2, 4]
    assert list(s.counts) == [2, 0, 1]


def test_merge_keeps_per_row_order():
    first = _set([0, 0, 1], [8, 6, 3], [2, 1])
    second = _set([0, 1, 1], [4, 9, 7], [1, 2])
    m = ActiveSet.merge([(np.array([1, 3]), first), (np.array([0, 2]), second)], 4)
    assert list(m.rows) == [0, 1, 1, 2, 2, 3]
    assert list(m.ids) == [4, 8, 6, 9, 7, 3]
    assert list(m.counts) == [1, 2, 2, 1]


def test_merge_of_nothing_is_empty():
    m = ActiveSet.merge([], 3)
    assert m.rows.size == 0 and m.ids.size == 0 and list(m.counts) == [0, 0, 0]


def test_select_then_merge_restores_a_real_active_set():
    cfg = KernelConfig(count=2000)
    rng = np.random.default_rng(3)
    layouts = [KernelLayout.sample(cfg, 4, rng) for _ in range(5)]
    index = GridIndex(layouts, cfg)
    learners = np.array([3, 0, 4, 1, 2])
    found = index.active(learners, rng.uniform(0, 10000, size=(5, 4)))
    keep = np.array([True, False, True, True, False])
    parts = [(np.flatnonzero(keep), found.select(keep)),
             (np.flatnonzero(~keep), found.select(~keep))]
    merged = ActiveSet.merge(parts, 5)
    np.testing.assert_array_equal(merged.rows, found.rows)
    np.testing.assert_array_equal(merged.ids, found.ids)
    np.testing.assert_array_equal(merged.counts, found.counts)


def test_reach_covers_a_radius_that_is_a_multiple_of_the_cell():
    # r = 2 cells and a state one ulp below a cell boundary: 4500 - 1499.9999999999998 rounds
    # to 3000.0, so the kernel two cells away is active and the index must search that far.
    config = KernelConfig(count=1, diameter_min=6000.0, diameter_max=6000.0,
                          space_size=10000.0, cell_size=1500.0)
    layout = KernelLayout(centers=np.array([[5000.0, 4500.0]]), radii=np.array([3000.0]))
    state = np.array([5000.0, np.nextafter(1500.0, 0.0)])
    assert brute_force_active(layout, state)[0, 0]
    assert list(GridIndex([layout], config).active_ids(0, state)) == [0]


# ------------------------------------------------------------------ gaussian (the report)


def _gaussian(count: int = 500, seed: int = 0) -> tuple:
    from reach_rl_ros.core.kernels import GaussianIndex

    config = KernelConfig(count=count, activation="gaussian", sigma=283.0, amplitude=2.5)
    layout = KernelLayout.sample(config, 2, np.random.default_rng(seed))
    return GaussianIndex([layout], config, [np.random.default_rng(seed + 1)]), layout


def test_gaussian_probability_is_the_formula_capped_at_one() -> None:
    index, layout = _gaussian()
    state = np.array([[5000.0, 5000.0]])
    p = index.probabilities(np.array([0]), state)[0]
    d2 = np.sum((layout.centers - state) ** 2, axis=1)
    np.testing.assert_allclose(p, np.minimum(1.0, 2.5 * np.exp(-d2 / (2 * 283.0**2))))
    assert p.max() <= 1.0


def test_gaussian_firing_rates_match_the_probabilities() -> None:
    index, layout = _gaussian()
    state = np.array([[4000.0, 6000.0]])
    learners = np.array([0])
    p = index.probabilities(learners, state)[0]
    draws = 4000
    counts = np.zeros(layout.count)
    for _ in range(draws):
        counts[index.active(learners, state).ids] += 1
    rates = counts / draws
    likely = p > 0.05
    assert likely.sum() >= 2
    # Binomial standard error: 5 sigma bands, and nothing fires that cannot.
    np.testing.assert_allclose(rates[likely], p[likely],
                               atol=float(5 * np.sqrt(0.25 / draws)))
    assert counts[p == 0.0].sum() == 0


def test_gaussian_coverage_is_about_four_and_a_half() -> None:
    """The report: "a coverage of about 4.5 kernels overlapping" (SEED_NOTES: ≈ 4.6)."""
    index, _ = _gaussian()
    rng = np.random.default_rng(3)
    states = rng.uniform(1000, 9000, size=(400, 2))  # away from the borders
    expected = index.probabilities(np.zeros(400, dtype=int), states).sum(axis=1)
    assert 4.0 < expected.mean() < 5.2


def test_gaussian_draws_are_seeded_per_learner() -> None:
    a, _ = _gaussian(seed=4)
    b, _ = _gaussian(seed=4)
    state = np.array([[5000.0, 5000.0]])
    for _ in range(20):
        np.testing.assert_array_equal(a.active(np.array([0]), state).ids,
                                      b.active(np.array([0]), state).ids)


def test_gaussian_draws_differ_between_seeds_and_depend_only_on_the_own_seed() -> None:
    """Two learners on one layout with streams of seeds 7 and 8 fire different kernels, and
    the second fires the same ones whether or not the first draws beside it."""
    from reach_rl_ros.core.kernels import GaussianIndex

    config = KernelConfig(count=500, activation="gaussian", sigma=283.0, amplitude=2.5)
    layout = KernelLayout.sample(config, 2, np.random.default_rng(0))
    pair = GaussianIndex([layout, layout], config,
                         [np.random.default_rng(7), np.random.default_rng(8)])
    alone = GaussianIndex([layout], config, [np.random.default_rng(8)])
    state = np.array([[5000.0, 5000.0]])
    p = alone.probabilities(np.array([0]), state)[0]
    assert ((p > 0.05) & (p < 0.95)).sum() >= 2  # some kernels fire only sometimes
    differed = 0
    for _ in range(20):
        both = pair.active(np.array([0, 1]), np.repeat(state, 2, axis=0))
        first = both.ids[both.rows == 0]
        second = both.ids[both.rows == 1] - layout.count
        np.testing.assert_array_equal(second, alone.active(np.array([0]), state).ids)
        differed += not np.array_equal(first, second)
    assert differed >= 10


@given(st.integers(0, 2**31 - 1), st.integers(1, 3))
def test_a_slice_fires_where_the_whole_field_does(seed: int, fixed_dims: int) -> None:
    """On the slice where the last coordinates are fixed, the sliced layout's kernels fire
    exactly where the whole field's do (away from rounding at a ball's surface), and no
    kernel outside the slice fires there."""
    rng = np.random.default_rng(seed)
    dims = 4 + fixed_dims
    layout = KernelLayout.sample(KernelConfig(count=3000, diameter_min=3000.0,
                                              diameter_max=7000.0), dims, rng)
    fixed = rng.uniform(0.0, 10000.0, fixed_dims)
    sliced, ids = slice_layout(layout, fixed)
    assert sliced.dims == 4 and sliced.count == ids.size > 0
    postures = rng.uniform(0.0, 10000.0, (200, 4))
    whole = brute_force_active(layout, np.hstack([postures, np.tile(fixed, (200, 1))]))
    part = brute_force_active(sliced, postures)
    d2 = squared_distances(layout.centers.T, np.hstack([postures, np.tile(fixed, (200, 1))]))
    clear = np.abs(d2 - layout.radii**2) > 1e-6 * layout.radii**2  # not on a surface
    assert np.array_equal(whole[:, ids][clear[:, ids]], part[clear[:, ids]])
    outside = np.setdiff1d(np.arange(layout.count), ids)
    assert not whole[:, outside].any()


def test_a_slice_of_a_kernel_shrinks_it_and_a_bad_slice_is_refused() -> None:
    layout = KernelLayout(centers=np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 9.0]]),
                          radii=np.array([5.0, 1.0]))
    sliced, ids = slice_layout(layout, np.array([0.0]))
    assert ids.tolist() == [0] and sliced.radii.tolist() == [4.0]  # √(5² − 3²)
    np.testing.assert_array_equal(sliced.centers, [[0.0, 0.0]])
    for bad in (np.array([]), np.zeros(3)):
        with pytest.raises(ValueError, match="a slice fixes"):
            slice_layout(layout, bad)

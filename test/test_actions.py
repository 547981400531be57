"""reach_rl_ros.core.actions: eqs. 2–4, motor noise, the constraint retry, per-learner streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach_rl_ros.config import ActionConfig
from reach_rl_ros.core.actions import (
    NormalStreams,
    action_deltas,
    motor_noise,
    normalised_steps,
    retry_inside,
    smooth,
    unit_rows,
)


def test_eq2_delta_is_increase_minus_decrease():
    q = np.array([[[3.0, 1.0], [0.5, 2.0], [0.0, 0.0], [-1.0, -4.0]]])
    np.testing.assert_array_equal(action_deltas(q), [[2.0, -1.5, 0.0, 3.0]])


def test_eq3_normalises_to_the_step_length_with_sign():
    deltas = np.array([[3.0, -4.0, 0.0, 0.0], [1e-3, 1e-3, -1e-3, 1e-3]])
    fallback = np.ones((2, 4))
    steps, explore = normalised_steps(deltas, 250.0, fallback, np.array([5, 9]))
    np.testing.assert_allclose(steps[0], [150.0, -200.0, 0.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(steps[1], [125.0, 125.0, -125.0, 125.0], rtol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 250.0, rtol=1e-14)
    np.testing.assert_array_equal(np.sign(steps), np.sign(deltas))
    assert not explore.any()


def test_eq3_amplitudes_are_abs_delta_over_norm():
    rng = np.random.default_rng(0)
    deltas = rng.normal(size=(100, 4)) * rng.uniform(1e-6, 1e3, size=(100, 1))
    steps, explore = normalised_steps(deltas, 9.0, rng.normal(size=(100, 4)),
                                      np.full(100, 3))
    amplitude = np.abs(deltas) / np.sqrt((deltas**2).sum(axis=1, keepdims=True))
    np.testing.assert_allclose(np.abs(steps) / 9.0, amplitude, rtol=1e-12)
    assert not explore.any()


def test_zero_delta_or_no_active_kernel_uses_the_fallback_direction():
    deltas = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0], [0.5, 0.0, 0.0, 0.0]])
    fallback = np.array([[0.0, 0.0, 2.0, 0.0], [0.0, -3.0, 0.0, 4.0], [9.0, 9.0, 9.0, 9.0]])
    counts = np.array([4, 0, 2])
    steps, explore = normalised_steps(deltas, 100.0, fallback, counts)
    np.testing.assert_array_equal(explore, [True, True, False])
    np.testing.assert_allclose(steps[0], [0.0, 0.0, 100.0, 0.0])
    np.testing.assert_allclose(steps[1], [0.0, -60.0, 0.0, 80.0])
    np.testing.assert_allclose(steps[2], [100.0, 0.0, 0.0, 0.0])


def test_unit_rows():
    v = np.array([[3.0, 4.0], [0.0, 0.0]])
    np.testing.assert_allclose(unit_rows(v), [[0.6, 0.8], [0.0, 0.0]])


def test_eq4_smoothing_numbers():
    current = np.array([[250.0, 0.0, 0.0, -100.0]])
    previous = np.array([[0.0, 250.0, 50.0, 100.0]])
    np.testing.assert_allclose(smooth(current, previous, 0.6), [[150.0, 100.0, 20.0, -20.0]])
    np.testing.assert_array_equal(smooth(current, previous, 1.0), current)


@pytest.mark.parametrize("dims", [1, 2, 3, 4])
def test_isotropic_noise_mean_norm_is_seven_percent_of_the_step(dims):
    rng = np.random.default_rng(dims)
    n = 200_000
    steps = unit_rows(rng.normal(size=(n, dims))) * rng.uniform(50.0, 500.0, size=(n, 1))
    noise = motor_noise(steps, rng.standard_normal((n, dims)), ActionConfig())
    ratio = np.linalg.norm(noise, axis=1) / np.linalg.norm(steps, axis=1)
    # The ratio's sd is ≈ 0.4·0.07; its mean over 2·10⁵ samples is known to well under 1 %.
    assert ratio.mean() == pytest.approx(0.07, rel=0.01)


def test_isotropic_noise_is_isotropic_and_scales_with_the_step():
    rng = np.random.default_rng(5)
    n = 200_000
    normals = rng.standard_normal((n, 4))
    along_axis = np.zeros((n, 4))
    along_axis[:, 0] = 250.0
    noise = motor_noise(along_axis, normals, ActionConfig())
    sd = noise.std(axis=0)
    # Same spread in every component, whatever the step's direction.
    np.testing.assert_allclose(sd, sd.mean(), rtol=0.02)
    np.testing.assert_allclose(np.abs(noise.mean(axis=0)), 0.0, atol=0.05 * sd.mean())
    doubled = motor_noise(2.0 * along_axis, normals, ActionConfig())
    np.testing.assert_allclose(doubled, 2.0 * noise, rtol=1e-14)


def test_per_component_noise_is_proportional_to_each_amplitude():
    rng = np.random.default_rng(6)
    n = 200_000
    steps = np.tile([200.0, -50.0, 0.0, 10.0], (n, 1))
    noise = motor_noise(steps, rng.standard_normal((n, 4)),
                        ActionConfig(noise_model="per_component"))
    assert np.all(noise[:, 2] == 0.0)
    sd = noise.std(axis=0)
    np.testing.assert_allclose(sd[[0, 1, 3]] / np.abs(steps[0, [0, 1, 3]]), 0.07, rtol=0.01)


def test_zero_noise_fraction_gives_no_noise():
    steps = np.ones((3, 4))
    for model in ("isotropic", "per_component"):
        cfg = ActionConfig(noise_fraction=0.0, noise_model=model)
        assert np.all(motor_noise(steps, np.ones((3, 4)), cfg) == 0.0)


def _streams(seeds, dims=4, block=7):
    return NormalStreams([np.random.default_rng(s) for s in seeds], dims, block=block)


def test_normal_streams_follow_each_learners_generator():
    streams = _streams([11, 12])
    got = np.stack([streams.draw(np.array([0]))[0] for _ in range(30)])  # crosses 4 blocks
    expected = np.random.default_rng(11).standard_normal((35, 4))[:30]
    np.testing.assert_array_equal(got, expected)


def test_normal_streams_do_not_depend_on_other_learners():
    alone = _streams([1, 2, 3])
    mixed = _streams([1, 2, 3])
    rng = np.random.default_rng(0)
    ours, theirs = [], []
    for _ in range(40):
        ours.append(alone.draw(np.array([1]))[0])
        # Other learners draw a varying number of times, in varying order, around learner 1.
        others = rng.permutation([0, 2])[: rng.integers(0, 3)]
        for _ in range(rng.integers(0, 3)):
            if others.size:
                mixed.draw(others)
        batch = np.concatenate([others, [1]])
        rng.shuffle(batch)
        out = mixed.draw(batch)
        theirs.append(out[np.flatnonzero(batch == 1)[0]])
    np.testing.assert_array_equal(np.stack(ours), np.stack(theirs))


def test_retry_inside_ends_inside_and_keeps_inside_proposals():
    rng = np.random.default_rng(7)
    n, dims = 500, 4
    low, high = np.zeros(dims), np.full(dims, 10000.0)
    states = rng.uniform(0.0, 10000.0, size=(n, dims))
    states[:100] = rng.uniform(0.0, 150.0, size=(100, dims))  # next to a corner
    proposals = states + rng.normal(scale=300.0, size=(n, dims))
    was_inside = np.all((proposals >= low) & (proposals <= high), axis=1)
    assert 0 < was_inside.sum() < n
    streams = _streams(range(n), dims)
    result, retries = retry_inside(states, proposals, low, high, np.arange(n), streams,
                                   250.0, 1000)
    assert np.all((result >= low) & (result <= high))
    np.testing.assert_array_equal(result[was_inside], proposals[was_inside])
    assert np.all(retries[was_inside] == 0) and np.all(retries[~was_inside] >= 1)
    # Replacements are random steps of the step length from the current state.
    np.testing.assert_allclose(np.linalg.norm(result[~was_inside] - states[~was_inside],
                                              axis=1), 250.0, rtol=1e-12)


def test_retry_inside_gives_up_by_staying_put():
    states = np.array([[0.0, 0.0], [5.0, 5.0]])
    proposals = np.array([[-1.0, 0.0], [6.0, 5.0]])
    low, high = np.zeros(2), np.full(2, 10.0)
    # A step of 100 from anywhere in a 10-unit box can never land inside.
    result, retries = retry_inside(states, proposals, low, high, np.arange(2),
                                   _streams([0, 1], dims=2), 100.0, 5)
    np.testing.assert_array_equal(result, [[0.0, 0.0], [6.0, 5.0]])
    np.testing.assert_array_equal(retries, [5, 0])


def test_isotropic_constant_is_the_mean_chi_norm():
    # E‖N(0, I_d)‖ = √2 Γ((d+1)/2) / Γ(d/2), the constant motor_noise divides by.
    for dims in (2, 4):
        value = math.sqrt(2) * math.gamma((dims + 1) / 2) / math.gamma(dims / 2)
        steps = np.zeros((1, dims))
        steps[0, 0] = 1.0
        normals = np.zeros((1, dims))
        normals[0, 0] = 1.0
        got = motor_noise(steps, normals, ActionConfig(noise_fraction=0.1))[0, 0]
        assert got == pytest.approx(0.1 / value, rel=1e-4)


@pytest.mark.parametrize("dims", [5, 6])
def test_isotropic_noise_mean_norm_in_more_than_four_dims(dims):
    rng = np.random.default_rng(dims)
    n = 200_000
    steps = unit_rows(rng.normal(size=(n, dims))) * 250.0
    noise = motor_noise(steps, rng.standard_normal((n, dims)), ActionConfig())
    ratio = np.linalg.norm(noise, axis=1) / 250.0
    assert ratio.mean() == pytest.approx(0.07, rel=0.01)


def test_a_port_drawing_from_learner_stream_continues_the_stream_exactly():
    """Drawing through learner_stream as its invariant says, then set_position, leaves the
    streams as draw() would (what the compiled engine relies on)."""
    ours, port = _streams([21, 22]), _streams([21, 22])
    assert port.block == 7
    for count in (3, 4, 9, 1):  # crosses block boundaries, and ends on one
        expected = np.stack([ours.draw(np.array([1]))[0] for _ in range(count)])
        stream = port.learner_stream(1)
        position, got = stream.position, []
        for _ in range(count):
            got.append(stream.buffer[position].copy())
            position += 1
            if position == port.block:
                stream.buffer[:] = stream.generator.standard_normal(stream.buffer.shape)
                position = 0
        port.set_position(1, position)
        np.testing.assert_array_equal(np.stack(got), expected)
        mine, theirs = ours.learner_stream(1), port.learner_stream(1)
        assert mine.position == theirs.position
        np.testing.assert_array_equal(mine.buffer, theirs.buffer)
        assert mine.generator.bit_generator.state == theirs.generator.bit_generator.state
    np.testing.assert_array_equal(ours.draw(np.array([0, 1])), port.draw(np.array([0, 1])))
    with pytest.raises(ValueError):
        port.set_position(0, port.block)
    with pytest.raises(IndexError):
        port.learner_stream(2)

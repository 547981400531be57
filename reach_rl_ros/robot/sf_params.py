"""The Soechting–Flanders four arm parameters: directions ↔ angles, and the natural posture.

Angles are radians here, in the order ``(theta, eta, beta, alpha)`` of ``PARAMETER_NAMES``,
in a shoulder-centred frame with x lateral (outward), y forward and z up:

- theta: upper-arm elevation, measured from the downward vertical;
- eta:   upper-arm yaw, from the forward axis toward lateral;
- beta:  forearm elevation, measured from the upward vertical;
- alpha: forearm yaw, from the forward axis toward lateral.

Upper arm u = (sin θ sin η, sin θ cos η, −cos θ); forearm f = (sin β sin α, sin β cos α, cos β)
(Soechting & Flanders 1989, as collected in ../shared/design/ARMAR3.md). numpy only, so the
learning core and a coach can use it without Pinocchio.
"""

from __future__ import annotations

import math

import numpy as np

PARAMETER_NAMES = ("upper_arm_elevation", "upper_arm_yaw", "forearm_elevation", "forearm_yaw")
"""Topic names of the four parameters, in the order used everywhere in the package."""


def upper_arm_direction(theta: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 3) of the upper arm for elevation θ and yaw η (radians)."""
    st = np.sin(theta)
    return np.stack([st * np.sin(eta), st * np.cos(eta), -np.cos(theta)], axis=-1)


def forearm_direction(beta: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Unit vectors (..., 3) of the forearm for elevation β and yaw α (radians)."""
    sb = np.sin(beta)
    return np.stack([sb * np.sin(alpha), sb * np.cos(alpha), np.cos(beta)], axis=-1)


def directions(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper-arm and forearm unit vectors for parameters (..., 4)."""
    p = np.asarray(params, dtype=float)
    return upper_arm_direction(p[..., 0], p[..., 1]), forearm_direction(p[..., 2], p[..., 3])


def parameters_from_directions(upper: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """The four parameters (..., 4) of upper-arm and forearm directions (need not be unit).

    Elevations are in [0, π]; yaws in (−π, π]. Where a segment is vertical its yaw is
    undefined and comes out as atan2 of two near-zeros; callers compare directions there.
    """
    u = np.asarray(upper, dtype=float)
    f = np.asarray(fore, dtype=float)
    # Yaws from the raw components: normalising first can flush a tiny component to zero
    # (and so turn the yaw of a nearly vertical segment), as the scalar version never does.
    eta = np.arctan2(u[..., 0], u[..., 1])
    alpha = np.arctan2(f[..., 0], f[..., 1])
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    f = f / np.linalg.norm(f, axis=-1, keepdims=True)
    theta = np.arccos(np.clip(-u[..., 2], -1.0, 1.0))
    beta = np.arccos(np.clip(f[..., 2], -1.0, 1.0))
    return np.stack([theta, eta, beta, alpha], axis=-1)


def parameters_of_segments(upper: np.ndarray, fore: np.ndarray) -> np.ndarray:
    """:func:`parameters_from_directions` for one posture, with scalar math (≈ 20× faster
    than the array version for a single pair; kinematics calls it on every FK)."""
    ux, uy, uz = upper.tolist() if isinstance(upper, np.ndarray) else map(float, upper)
    fx, fy, fz = fore.tolist() if isinstance(fore, np.ndarray) else map(float, fore)
    nu = math.sqrt(ux * ux + uy * uy + uz * uz)
    nf = math.sqrt(fx * fx + fy * fy + fz * fz)
    return np.array([math.acos(max(-1.0, min(1.0, -uz / nu))), math.atan2(ux, uy),
                     math.acos(max(-1.0, min(1.0, fz / nf))), math.atan2(fx, fy)])


def segment_directions(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`directions` for one posture (4,), with scalar math."""
    theta, eta, beta, alpha = (float(v) for v in params)
    st, sb = math.sin(theta), math.sin(beta)
    return (np.array([st * math.sin(eta), st * math.cos(eta), -math.cos(theta)]),
            np.array([sb * math.sin(alpha), sb * math.cos(alpha), math.cos(beta)]))


def unwrap_yaws(params: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Shift both yaws by whole turns to lie within π of ``reference``'s (same direction)."""
    out = np.array(params, dtype=float, copy=True)
    ref = np.asarray(reference, dtype=float)
    for k in (1, 3):
        out[..., k] = ref[..., k] + (out[..., k] - ref[..., k] + np.pi) % (2 * np.pi) - np.pi
    return out


AT_SHOULDER_M = 1e-9
"""Targets closer to the shoulder than this (metres) have no pointing direction:
:func:`natural_posture` refuses them (see there)."""


def _shoulder_distance(t: np.ndarray) -> np.ndarray:
    """Distance (m) of shoulder-frame points (..., 3) from the shoulder."""
    # hypot, not sqrt(x² + y² + z²): the squares of a tiny target underflow to zero
    return np.hypot(np.hypot(t[..., 0], t[..., 1]), t[..., 2])


def points_at(target: np.ndarray) -> bool | np.ndarray:
    """Whether :func:`natural_posture` has a posture for ``target`` (..., 3; shoulder frame,
    metres): at least :data:`AT_SHOULDER_M` from the shoulder. An array for a batch."""
    far = _shoulder_distance(np.asarray(target, dtype=float)) >= AT_SHOULDER_M
    return bool(far) if np.ndim(far) == 0 else far


def natural_posture(target: np.ndarray, scale: float | np.ndarray = 1.0) -> np.ndarray:
    """The four parameters (radians) of the human posture pointing at ``target``.

    ``target`` (..., 3) is in metres in the shoulder-centred frame. Soechting & Flanders'
    "pointing in the dark" regression, with R the distance in cm (divided by ``scale`` for a
    robot whose arm is ``scale`` times a human's), χ the azimuth atan2(x, y) and ψ the
    elevation above the horizontal, in degrees:
    θ = −4.0 + 1.10 R + 0.90 ψ,  β = 39.4 + 0.54 R − 1.06 ψ,
    η = 13.2 + 0.86 χ + 0.11 ψ,  α = −10.0 + 1.08 χ − 0.35 ψ.

    ``scale`` is a positive number, or an array of them that broadcasts against the target's
    leading dimensions (one posture per scale: a target (3,) and scales (n,) give (n, 4)).
    Scale the arm here rather than dividing the target by it: χ and ψ are those of the
    target itself, so they cannot change when a tiny target/scale rounds to zero.

    At the shoulder there is nothing to point at: χ and ψ are undefined there (atan2 of
    zeros, whose result depends on the signs of the zeros), and any posture returned would
    be an arbitrary one that the caller cannot tell from a real answer. A target less than
    :data:`AT_SHOULDER_M` (1e-9 m) from the shoulder therefore raises ValueError, which
    names its distance; :func:`points_at` tells beforehand. Targets farther away keep the
    regression as published, however close (the direction of a point 1e-9 m away is still
    exact in floating point).
    """
    t = np.asarray(target, dtype=float)
    if t.shape[-1:] != (3,):
        raise ValueError(f"target must have 3 coordinates, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"target must be finite, got {t}")
    s = np.asarray(scale, dtype=float)
    if not np.all(np.isfinite(s) & (s > 0)):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    distance = _shoulder_distance(t)
    if np.any(distance < AT_SHOULDER_M):
        nearest = float(np.min(distance))
        raise ValueError(f"target is {nearest:.3g} m from the shoulder (less than "
                         f"AT_SHOULDER_M = {AT_SHOULDER_M:g} m): no pointing direction there")
    x, y, z = t[..., 0], t[..., 1], t[..., 2]
    r_cm = 100.0 * distance / s
    chi = np.degrees(np.arctan2(x, y))
    psi = np.degrees(np.arctan2(z, np.hypot(x, y)))
    theta = -4.0 + 1.10 * r_cm + 0.90 * psi
    eta = 13.2 + 0.86 * chi + 0.11 * psi
    beta = 39.4 + 0.54 * r_cm - 1.06 * psi
    alpha = -10.0 + 1.08 * chi - 0.35 * psi
    return np.radians(np.stack(np.broadcast_arrays(theta, eta, beta, alpha), axis=-1))

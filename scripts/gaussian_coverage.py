"""Expected active gaussian kernels in the coaching arena (docs/DECISIONS.md, "Coaching" 1).

    .venv/bin/python scripts/gaussian_coverage.py

Σ p_k = Σ min(1, A·exp(−δ²/2σ²)) at random points: inside [1000, 9000]² for 20 layouts (away
from the borders, where kernels are lost), and over the whole arena for layout 0.
"""

from __future__ import annotations

import numpy as np

from reach_rl_ros.config import KernelConfig
from reach_rl_ros.core.kernels import GaussianIndex, KernelLayout


def expected_active(seed: int, low: float, high: float, points: int) -> float:
    config = KernelConfig(count=500, activation="gaussian", sigma=283.0, amplitude=2.5)
    layout = KernelLayout.sample(config, 2, np.random.default_rng(seed))
    index = GaussianIndex([layout], config, [np.random.default_rng(0)])
    states = np.random.default_rng(100 + seed).uniform(low, high, (points, 2))
    return float(index.probabilities(np.zeros(points, dtype=int), states).sum(axis=1).mean())


def main() -> None:
    inside = [expected_active(seed, 1000.0, 9000.0, 2000) for seed in range(20)]
    print(f"inside [1000, 9000]²: mean {np.mean(inside):.2f} over 20 layouts "
          f"({min(inside):.2f}–{max(inside):.2f})")
    print(f"whole arena, layout 0: {expected_active(0, 0.0, 10000.0, 4000):.2f}")


if __name__ == "__main__":
    main()

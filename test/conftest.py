"""Shared settings for the core unit tests."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

# No deadlines: the first lookup of a grid cell does more work than the later ones, and the
# suite must not depend on machine speed. The example count is kept moderate so that the
# whole suite stays well inside a minute; raise it with HYPOTHESIS_PROFILE=thorough.
settings.register_profile(
    "default",
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile(
    "thorough",
    deadline=None,
    max_examples=1000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def pytest_configure(config):
    # Also declared in pyproject.toml; repeated here so the tests run without it.
    config.addinivalue_line("markers", "slow: long-running test (deselect with -m 'not slow')")

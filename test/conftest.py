"""Shared settings for the core unit tests."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

SUPPRESSED = [HealthCheck.too_slow, HealthCheck.data_too_large]
EXAMPLES = 60
# Hypothesis' own defaults, as the parent of every profile here. Without a parent a profile
# inherits from the profile loaded at the time, and Hypothesis loads its own "ci" profile
# when CI is set: "default" and "thorough" would then be derandomized too.
BASE = settings.get_profile("default")

# No deadlines: the first lookup of a grid cell does more work than the later ones, and the
# suite must not depend on machine speed. The example count is kept moderate so that the
# whole suite stays well inside a minute; raise it with HYPOTHESIS_PROFILE=thorough.
#
# default:  local runs; random draws, so every run may find something new. Failures are
#           kept in the example database (.hypothesis/, git-ignored) and replayed first.
# ci:       what CI runs; derandomized: each test's draws are seeded from a hash of the
#           test (its source, with the Hypothesis and Python versions), so the same commit
#           draws the same examples on every clone. derandomize=True implies database=None
#           in Hypothesis (passing a database as well is refused), so no .hypothesis/examples
#           left by earlier local runs is read or written, and a CI result cannot depend on
#           one. Hypothesis does write .hypothesis/constants/, a cache of the constants it
#           collects from the project's modules, keyed by each module's source hash: the
#           same as computing them afresh, so it carries nothing from run to run. Those
#           constants come from the modules loaded so far, so the draws are fixed for one
#           command, but a test file run alone can draw other examples than the whole suite:
#           replay a CI failure with its blob (print_blob). This replaces Hypothesis' own
#           "ci" profile (which it loads when CI is set) with our count and health checks.
# thorough: many more random examples, to look for new failures on purpose.
settings.register_profile(
    "default",
    parent=BASE,
    derandomize=False,
    deadline=None,
    max_examples=EXAMPLES,
    suppress_health_check=SUPPRESSED,
)
settings.register_profile(
    "ci",
    parent=BASE,
    derandomize=True,
    deadline=None,
    max_examples=EXAMPLES,
    print_blob=True,
    suppress_health_check=SUPPRESSED,
)
settings.register_profile(
    "thorough",
    parent=BASE,
    derandomize=False,
    deadline=None,
    max_examples=1000,
    suppress_health_check=SUPPRESSED,
)


def profile_name(environ: Mapping[str, str]) -> str:
    """HYPOTHESIS_PROFILE if set (and not empty); else ``ci`` when CI is "true" (as CI
    services and .ci/run set it); else ``default``. scripts/test.sh decides the same way."""
    chosen = environ.get("HYPOTHESIS_PROFILE", "")
    if chosen:
        return chosen
    return "ci" if environ.get("CI") == "true" else "default"


settings.load_profile(profile_name(os.environ))


def pytest_report_header(config):
    return f"hypothesis profile: {settings.get_current_profile_name()}"


def pytest_configure(config):
    # Also declared in pyproject.toml; repeated here so the tests run without it.
    config.addinivalue_line("markers", "slow: long-running test (deselect with -m 'not slow')")
    config.addinivalue_line("markers", SERIAL_MARKER)


SERIAL_WORDS = re.compile(r"\b(rclpy|rosgraph|reach_rl_ros\.nodes|hypothesis|ray|colcon)\b")
"""What makes a test module run in scripts/test.sh's serial pass: ROS graphs and nodes (DDS
discovery and domain ids are machine-wide), Ray and colcon (each spawns workers of its own),
and Hypothesis (in the ci profile its draws depend on the modules loaded before, which a
parallel pass would make depend on the scheduling)."""
SERIAL_MARKER = ("serial: runs in scripts/test.sh's serial pass (set from the module's source "
                 "by test/conftest.py; the other tests run in parallel)")


def needs_serial_pass(source: str, marked_ros: bool) -> bool:
    """Whether a test module (its source) belongs in the serial pass."""
    return marked_ros or SERIAL_WORDS.search(source) is not None


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Mark the serial tests before ``-m`` selects among them."""
    sources: dict[Path, str] = {}
    for item in items:
        path = Path(item.fspath)
        if path not in sources:
            sources[path] = path.read_text(encoding="utf-8")
        if needs_serial_pass(sources[path], item.get_closest_marker("ros") is not None):
            item.add_marker(pytest.mark.serial)


@pytest.fixture(autouse=True)
def no_callback_error_caught():
    """A node's guard keeps it alive through an unexpected exception; a test still fails on
    one (node_logic.robust.CAUGHT collects them in this process)."""
    from reach_rl_ros.node_logic import robust

    before = len(robust.CAUGHT)
    yield
    caught = robust.CAUGHT[before:]
    assert not caught, f"a callback guard caught {len(caught)} exception(s): {caught}"


@pytest.fixture
def graph(tmp_path):
    """A ROS graph of node processes on a domain of its own (test/rosgraph.py), stopped
    after the test; imported only by the tests that use it (the core's tests need no ROS)."""
    from rosgraph import RosGraph

    with RosGraph(tmp_path) as g:
        yield g

"""test/conftest.py: the Hypothesis profiles, and which one a run gets from its environment.

The ``ci`` profile is what makes a CI run reproducible: the same examples on every clone of a
commit, and no example database for earlier local runs to leak through.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import conftest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st


def draws_under(profile: settings) -> list[tuple[int, float]]:
    """The examples one small property test is called with under ``profile`` (a fresh test
    function each call, from the same source, as in a new process on another clone)."""
    seen: list[tuple[int, float]] = []

    @settings(parent=profile)
    @given(st.integers(-(2**60), 2**60), st.floats(-1e6, 1e6, allow_nan=False))
    def collect(n: int, x: float) -> None:
        seen.append((n, x))

    collect()
    return seen


def test_the_ci_profile_is_derandomized_with_a_fixed_count_and_no_database() -> None:
    ci = settings.get_profile("ci")
    assert ci.derandomize is True
    assert ci.max_examples == conftest.EXAMPLES == 60
    assert ci.database is None  # derandomize=True implies it: no .hypothesis/ read or written
    assert ci.deadline is None
    assert ci.print_blob is True
    assert set(ci.suppress_health_check) == {HealthCheck.too_slow, HealthCheck.data_too_large}
    default, thorough = settings.get_profile("default"), settings.get_profile("thorough")
    assert ci.suppress_health_check == default.suppress_health_check
    assert default.derandomize is False and default.max_examples == ci.max_examples
    assert thorough.derandomize is False and thorough.max_examples > ci.max_examples


def test_a_property_test_draws_the_same_examples_twice_under_ci() -> None:
    ci = settings.get_profile("ci")
    first, second = draws_under(ci), draws_under(ci)
    assert len(first) == ci.max_examples
    assert len(set(first)) > ci.max_examples // 2  # real draws, not one repeated value
    assert first == second
    # The comparison can fail: random draws (the local profile's) differ from run to run.
    # 60 pairs from 2**61 integers and floats coincide with probability ~0.
    local = settings(parent=settings.get_profile("default"), database=None)
    assert draws_under(local) != draws_under(local)


def test_the_profile_comes_from_the_environment() -> None:
    name = conftest.profile_name
    assert name({}) == "default"
    assert name({"CI": "true"}) == "ci"
    assert name({"CI": "false"}) == "default"
    assert name({"CI": "1"}) == "default"  # only CI=true, as scripts/test.sh
    assert name({"HYPOTHESIS_PROFILE": "thorough"}) == "thorough"
    assert name({"HYPOTHESIS_PROFILE": "thorough", "CI": "true"}) == "thorough"
    assert name({"HYPOTHESIS_PROFILE": "", "CI": "true"}) == "ci"
    assert name({"HYPOTHESIS_PROFILE": "default", "CI": "true"}) == "default"


def test_a_fresh_process_on_ci_loads_ci_and_keeps_default_random(tmp_path: Path) -> None:
    """End to end, as on a CI machine: Hypothesis loads its own "ci" profile when CI is set,
    before conftest runs; the profiles here must not inherit from it (its database=None
    would otherwise turn up in "default")."""
    script = ("import conftest; from hypothesis import settings as s; "
              "d, t = s.get_profile('default'), s.get_profile('thorough'); "
              "print(s.get_current_profile_name(), d.derandomize, t.derandomize, "
              "d.database is None, t.database is None, s.default.database is None)")
    for ci, want in (("true", "ci False False False False True"),
                     (None, "default False False False False False")):
        env = {k: v for k, v in os.environ.items() if k not in ("CI", "HYPOTHESIS_PROFILE")}
        env["PYTHONPATH"] = str(Path(__file__).parent)
        if ci is not None:
            env["CI"] = ci
        out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                             capture_output=True, text=True, check=True)
        assert out.stdout.split() == want.split(), out.stderr


def test_modules_that_share_something_machine_wide_go_to_the_serial_pass() -> None:
    """scripts/test.sh runs the others in parallel; a ROS graph, Ray, colcon or Hypothesis
    (its ci draws depend on the modules loaded before) must not be among them."""
    for source in ("import rclpy", "from rosgraph import RosGraph",
                   "from reach_rl_ros.nodes import learner", "from hypothesis import given",
                   "ray.init(num_cpus=1)", "subprocess.run(['colcon', 'build'])"):
        assert conftest.needs_serial_pass(source, marked_ros=False), source
    assert conftest.needs_serial_pass("import numpy", marked_ros=True)
    for source in ("import numpy as np", "x = np.array([1.0])", "an x-ray_like name"):
        assert not conftest.needs_serial_pass(source, marked_ros=False), source

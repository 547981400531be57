#!/usr/bin/env bash
# Lint and test: bootstrap the venv, run ruff on the code folders that exist, then pytest.
# Exits non-zero if either fails (pytest's exit code 5, "no tests collected", counts as failure).
# Extra arguments go to pytest (one pass), e.g. `bash scripts/test.sh -m 'not slow'`.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

bash scripts/bootstrap.sh

# Keep ROS 2 discovery on this machine (no multicast onto the network) unless told otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

# Hypothesis profile (test/conftest.py): HYPOTHESIS_PROFILE if set; on CI (CI=true, as CI
# services set it) the derandomized `ci` profile, so that a commit draws the same examples on
# every clone and uses no example database; else `default` (random draws, for local runs).
if [[ -z "${HYPOTHESIS_PROFILE:-}" && "${CI:-}" == "true" ]]; then
    export HYPOTHESIS_PROFILE=ci
fi
echo "test.sh: hypothesis profile ${HYPOTHESIS_PROFILE:-default}"

dirs=()
for d in reach_rl_ros test bench scripts launch; do
    [[ -d "$d" ]] && dirs+=("$d")
done

ruff_rc=0
echo "test.sh: ruff check ${dirs[*]}"
.venv/bin/ruff check "${dirs[@]}" || ruff_rc=$?

# With no arguments, two passes: the tests that share nothing machine-wide on all cores
# (pytest-xdist), then the serial ones (ROS graphs, Ray, colcon, Hypothesis; test/conftest.py
# marks them) one after the other. With arguments, one pass of exactly what they select.
pytest_rc=0
if [[ $# -gt 0 ]]; then
    echo "test.sh: pytest $*"
    .venv/bin/python -m pytest -q "$@" || pytest_rc=$?
else
    echo "test.sh: pytest, parallel pass"
    .venv/bin/python -m pytest -q -n auto -m "not serial" || pytest_rc=$?
    echo "test.sh: pytest, serial pass"
    .venv/bin/python -m pytest -q -m serial || pytest_rc=$?
fi

if [[ $ruff_rc -ne 0 ]]; then
    echo "test.sh: FAIL: ruff exited with $ruff_rc" >&2
fi
if [[ $pytest_rc -ne 0 ]]; then
    echo "test.sh: FAIL: pytest exited with $pytest_rc" >&2
fi
if [[ $ruff_rc -ne 0 || $pytest_rc -ne 0 ]]; then
    exit 1
fi
echo "test.sh: OK"

#!/usr/bin/env bash
# Lint and test: bootstrap the venv, run ruff on the code folders that exist, then pytest.
# Exits non-zero if either fails (pytest's exit code 5, "no tests collected", counts as failure).
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -m 'not slow'`.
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

pytest_rc=0
echo "test.sh: pytest"
.venv/bin/python -m pytest -q "$@" || pytest_rc=$?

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

#!/usr/bin/env bash
# The learning core on what a ROS 2 Jazzy install has: Python 3.12 with numpy < 2.
#   - builds a throw-away venv (default /tmp/reach_rl_ros_numpy1) with numpy<2, numba, scipy,
#     matplotlib, tqdm, pyyaml, pytest, hypothesis and gymnasium (no ROS, no Pinocchio: pin
#     needs numpy 2);
#   - runs the core's tests from this checkout, including the compiled engine's bit-identity
#     tests, and deselects the tests that need Pinocchio (ARMAR-III) or ROS.
# Not part of CI (it installs a second environment); run it before changing numerics.
#   PYTHON312=/path/to/python3.12 bash scripts/numpy1_check.sh
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-/tmp/reach_rl_ros_numpy1}"
is_312() { "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' >/dev/null 2>&1; }
if [[ -z "${PYTHON312:-}" ]]; then
    for candidate in python3.12 /usr/bin/python3.12 "$HOME"/.pyenv/versions/3.12*/bin/python3.12; do
        if is_312 "$candidate"; then PYTHON312="$candidate"; break; fi
    done
fi
if [[ -z "${PYTHON312:-}" ]] || ! is_312 "$PYTHON312"; then
    echo "numpy1_check: ERROR: needs Python 3.12; set PYTHON312=/path/to/python3.12" >&2
    exit 1
fi
if [[ ! -x "$VENV/bin/python" ]]; then
    "$PYTHON312" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    'numpy<2' 'numba>=0.68' scipy matplotlib tqdm pyyaml pytest hypothesis 'gymnasium>=1.0'
"$VENV/bin/python" -c 'import numpy, numba; print("numpy", numpy.__version__, "numba", numba.__version__)'

cd "$REPO"
# Test files of the core; the ones needing Pinocchio are deselected by name below.
FILES=(test_actions test_arena2d test_coaching test_experiment test_kernels test_learner_loop
       test_qfield test_rewards test_session test_sf_params test_agent test_config
       test_paper_arm test_core_imports test_coach test_joint_motion test_node_config
       test_ros_parameters test_params_file test_urdf
       test_compiled test_gym_envs test_gym_agent)
ARGS=()
for f in "${FILES[@]}"; do ARGS+=("test/$f.py"); done
PYTHONPATH="$REPO" "$VENV/bin/python" -m pytest -q -p no:cacheprovider "${ARGS[@]}" \
    -k "not armar3 and not ideal_arm and not coached_trials and not missing_coach and not coaching_speeds_up and not policy_teacher and not policy_without and not coach_defaults"

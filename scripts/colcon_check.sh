#!/usr/bin/env bash
# Build reach_rl_ros the ROS 2 way in a throw-away colcon workspace and check what colcon made:
#   colcon list     -> the package is found as (ros.ament_python)
#   colcon build    -> --packages-select reach_rl_ros succeeds
#   ament index     -> get_package_share_directory / get_package_prefix find it, and
#                      <prefix>/lib/reach_rl_ros (where `ros2 run` looks for executables) exists.
# The repository is copied (tracked and untracked-but-not-ignored files, via git ls-files), so
# the build never writes build/, install/ or *.egg-info into the work tree.
# Env: VENV (default <repo>/.venv), COLCON_CHECK_KEEP=1 keeps the temp workspace.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$REPO/.venv}"
PKG=reach_rl_ros

die() { echo "colcon_check: FAIL: $*" >&2; exit 1; }

if [[ -x "$VENV/bin/colcon" ]]; then
    COLCON="$VENV/bin/colcon"
    PYTHON="$VENV/bin/python"
elif command -v colcon >/dev/null 2>&1; then
    COLCON="$(command -v colcon)"
    PYTHON="$(command -v python3)"
else
    die "colcon not found (run scripts/bootstrap.sh first)"
fi

WS="$(mktemp -d "${TMPDIR:-/tmp}/reach_rl_ros_colcon.XXXXXX")"
if [[ "${COLCON_CHECK_KEEP:-0}" == 1 ]]; then
    echo "colcon_check: keeping workspace $WS"
else
    trap 'rm -rf "$WS"' EXIT
fi
mkdir -p "$WS/src/$PKG"

# Copy the package sources.
if git -C "$REPO" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    (cd "$REPO" && git ls-files -z --cached --others --exclude-standard) |
        (cd "$REPO" && while IFS= read -r -d '' f; do
            [[ -f "$f" ]] && printf '%s\0' "$f"
        done) |
        (cd "$REPO" && xargs -0 cp --parents -t "$WS/src/$PKG")
else
    tar -C "$REPO" --exclude=.venv --exclude=.git --exclude=build --exclude=install \
        --exclude=log --exclude=results --exclude='*.egg-info' --exclude=__pycache__ -cf - . |
        tar -C "$WS/src/$PKG" -xf -
fi
[[ -f "$WS/src/$PKG/package.xml" ]] || die "package.xml was not copied into the workspace"

cd "$WS"

echo "colcon_check: colcon list"
LIST="$("$COLCON" list)"
echo "$LIST"
grep -Eq "^$PKG[[:space:]].*\(ros\.ament_python\)" <<<"$LIST" ||
    die "colcon list does not show $PKG as (ros.ament_python)"

echo "colcon_check: colcon build --packages-select $PKG"
"$COLCON" build --packages-select "$PKG" --event-handlers console_direct- >/dev/null ||
    { cat log/latest_build/"$PKG"/stdout_stderr.log 2>/dev/null || true; die "colcon build failed"; }

[[ -f install/setup.sh ]] || die "install/setup.sh was not generated"
# colcon's setup scripts reference unset variables; source them without -u.
set +u
# shellcheck disable=SC1091
. install/setup.sh
set -u
[[ -n "${AMENT_PREFIX_PATH:-}" ]] || die "AMENT_PREFIX_PATH is empty after sourcing install/setup.sh"

echo "colcon_check: ament index"
INSTALL="$WS/install" "$PYTHON" - <<'PY'
import os
import sys

from ament_index_python.packages import get_package_prefix, get_package_share_directory

pkg = "reach_rl_ros"
install = os.path.realpath(os.environ["INSTALL"])
share = os.path.realpath(get_package_share_directory(pkg))
prefix = os.path.realpath(get_package_prefix(pkg))
errors = []
if not share.startswith(install + os.sep):
    errors.append(f"share directory {share} is not inside {install}")
if not os.path.isfile(os.path.join(share, "package.xml")):
    errors.append(f"{share}/package.xml is missing")
libexec = os.path.join(prefix, "lib", pkg)
if not os.path.isdir(libexec):
    errors.append(f"{libexec} (ros2 run's executable folder) is missing")
else:
    # What `ros2 run reach_rl_ros <name>` looks up: <prefix>/lib/<package>/<name>, executable.
    for name in ("arm_sim", "kinematics", "learner", "coach", "reach-rl"):
        exe = os.path.join(libexec, name)
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            errors.append(f"{exe} is missing or not executable")
for data in ("config/arm_sim.yaml", "config/kinematics.yaml", "config/learner.yaml",
             "config/coach.yaml",
             "config/experiment.yaml", "urdf/armar3.urdf", "launch/reach.launch.py",
             "rviz/reach.rviz"):
    if not os.path.isfile(os.path.join(share, data)):
        errors.append(f"{share}/{data} is missing")
site = os.path.join(prefix, "lib", f"python{sys.version_info.major}.{sys.version_info.minor}",
                    "site-packages", pkg, "__init__.py")
if not os.path.isfile(site):
    errors.append(f"{site} is missing")
print("share: ", share)
print("prefix:", prefix)
for e in errors:
    print("colcon_check: FAIL:", e, file=sys.stderr)
sys.exit(1 if errors else 0)
PY

echo "colcon_check: start the installed kinematics executable with its installed params file"
PREFIX="$("$PYTHON" -c 'from ament_index_python.packages import get_package_prefix as p; print(p("reach_rl_ros"))')"
SHARE="$("$PYTHON" -c 'from ament_index_python.packages import get_package_share_directory as s; print(s("reach_rl_ros"))')"
NODE_LOG="$WS/kinematics.log"
ROS_DOMAIN_ID="${COLCON_CHECK_DOMAIN:-97}" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    "$PREFIX/lib/$PKG/kinematics" --ros-args --params-file "$SHARE/config/kinematics.yaml" \
    >"$NODE_LOG" 2>&1 &
NODE_PID=$!
for _ in $(seq 1 100); do
    grep -q "arm right_shoulder_1_joint" "$NODE_LOG" && break
    kill -0 "$NODE_PID" 2>/dev/null || break
    sleep 0.2
done
grep -q "arm right_shoulder_1_joint" "$NODE_LOG" ||
    { cat "$NODE_LOG"; kill "$NODE_PID" 2>/dev/null || true; die "installed kinematics did not start"; }
kill -INT "$NODE_PID"
NODE_RC=0
wait "$NODE_PID" || NODE_RC=$?
[[ "$NODE_RC" == 0 ]] || { cat "$NODE_LOG"; die "installed kinematics exited with $NODE_RC on SIGINT"; }
echo "colcon_check: installed kinematics started from $PREFIX/lib/$PKG and stopped cleanly"

echo "colcon_check: OK"

#!/usr/bin/env bash
# Create or refresh the project's virtual environment in <repo>/.venv (idempotent).
#   - needs python3.11 (override with PYTHON=/path/to/python3.11)
#   - installs requirements-dev.txt (which includes requirements.txt) and the package itself in
#     editable mode
#   - skips all installing while .venv/.stamp-<hash> matches the requirements files, setup.py,
#     setup.cfg and this script
#     (FORCE=1 reinstalls anyway)
# Editable install: pip (PEP 660) ignores setup.cfg's [develop] script_dir, so the `reach-rl`
# script lands in .venv/bin; the project's scripts call `python -m reach_rl_ros.cli` anyway.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$REPO/.venv"
PYTHON="${PYTHON:-python3.11}"

log() { echo "bootstrap: $*" >&2; }

cd "$REPO"

hash="$(cat requirements.txt requirements-dev.txt setup.py setup.cfg scripts/bootstrap.sh | sha256sum | cut -c1-16)"
stamp="$VENV/.stamp-$hash"

venv_ok() {
    [[ -x "$VENV/bin/python" ]] &&
        "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null
}

if venv_ok && [[ -f "$stamp" && "${FORCE:-0}" != 1 ]]; then
    log ".venv is up to date ($(basename "$stamp"))"
    exit 0
fi

if ! venv_ok; then
    if ! command -v "$PYTHON" >/dev/null 2>&1 ||
        ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
        echo "bootstrap: ERROR: Python 3.11 is required but '$PYTHON' was not found or is not" \
            "Python 3.11. Install python3.11 (with its venv module) or set PYTHON=/path/to/python3.11." >&2
        exit 1
    fi
    if [[ -e "$VENV" ]]; then
        log "$VENV is not a working Python 3.11 venv; recreating it"
        rm -rf "$VENV"
    fi
    log "creating $VENV with $("$PYTHON" --version 2>&1)"
    "$PYTHON" -m venv "$VENV"
fi

PIP=("$VENV/bin/python" -m pip --disable-pip-version-check)
export PIP_NO_INPUT=1

log "upgrading pip"
"${PIP[@]}" install --quiet --upgrade pip
# setuptools >=64 for PEP 660 editable installs with --no-build-isolation (below), and <80 as
# colcon-core requires (Python 3.11's venv ships 65.x, so normally a no-op; hence no --upgrade).
# wheel: setuptools <70.1 needs it for bdist_wheel, which editable installs use.
"${PIP[@]}" install --quiet 'setuptools>=64,<80' wheel

log "installing requirements-dev.txt"
"${PIP[@]}" install --quiet -r requirements-dev.txt

log "installing reach_rl_ros in editable mode"
# No build isolation: build with the venv's setuptools (the one colcon uses too) instead of
# fetching the newest setuptools into a temporary build environment.
"${PIP[@]}" install --quiet --no-build-isolation --no-deps -e .

rm -f "$VENV"/.stamp-*
touch "$stamp"
log "done ($(basename "$stamp"))"

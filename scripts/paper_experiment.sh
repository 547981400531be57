#!/usr/bin/env bash
# The paper experiment (no ROS): reward structure D with punishment 35, 50 repeats on 2
# processes, then its figure (docs/figures/main.png was made this way). Extra arguments go to
# the experiment command, e.g. `bash scripts/paper_experiment.sh --seed 7`.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

bash scripts/bootstrap.sh

export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
mkdir -p results

.venv/bin/python -m reach_rl_ros.cli experiment --reward D --punishment 35 --repeats 50 \
    --jobs 2 --out results/paper_experiment.json "$@"
.venv/bin/python -m reach_rl_ros.cli plot results/paper_experiment.json --out results/paper_experiment.png

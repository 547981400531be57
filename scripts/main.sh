#!/usr/bin/env bash
# The main job: `reach-rl demo`, the ROS 2 graph (arm_sim, kinematics, learner) in one process
# learning to reach a target with the simulated ARMAR-III arm. Prints one line per trial and
# writes results/demo/{weights.npz,trials.json,learning_curve.png,params.yaml}. Extra
# arguments go to the demo, e.g. `bash scripts/main.sh --trials 50 --seed 3`.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

bash scripts/bootstrap.sh

# Keep ROS 2 discovery on this machine (no multicast onto the network) unless told otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

.venv/bin/python -m reach_rl_ros.cli demo --out results/demo "$@"

#!/usr/bin/env bash
# Re-run every sweep quoted in docs/RESULTS.md and docs/DECISIONS.md (about 35 min on 2 cores).
# Results go to results/sweeps/ (per-condition JSON with all runs) and the index files with the
# summaries to docs/sweeps/. --resume skips conditions already run with an identical config.
# PAPER_ARM_ONLY=1 OUT=results/verify: only the paper-arm sweeps (minutes with the compiled engine),
# into OUT and not copied to docs/; then `scripts/compare_sweeps.py docs/sweeps results/verify`
# says whether every committed summary was reproduced exactly.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
bash scripts/bootstrap.sh
RL=(.venv/bin/python -m reach_rl_ros.cli)
OUT="${OUT:-results/sweeps}"
JOBS="${JOBS:-2}"
# Most tables were measured with the learner that was the default until 2026-12-15, μ = 1 and
# γ = 0, beyond eq. 5's μ < 1 (config.presets.BEYOND_PAPER_LEARNER): sweep() pins it (a sweep's
# own --set, --grid or --vary of these keys still wins). faithful_sweep() runs the default,
# paper-faithful learner (μ 0.97, γ 0.4).
BEYOND_PAPER=(--set learning.learning_rate=1.0 --set learning.discount=0)
faithful_sweep() { "${RL[@]}" sweep --resume --quiet --jobs "$JOBS" --out-dir "$OUT" "$@"; }
sweep() { faithful_sweep "${BEYOND_PAPER[@]}" "$@"; }

# The search for a paper-faithful learner (μ < 1, γ < 1) that meets the bar on D + 35: μ × γ
# on seeds 0-3, the chosen one on seeds 4-7, and the seed's open readings with it.
faithful_sweep --name faithful_mu_gamma --repeats 50 --reward D --punishment 35 \
    --grid learning.learning_rate=0.9,0.95,0.99 --grid learning.discount=0,0.3,0.6,0.9 \
    --grid protocol.seed=0,1,2,3
faithful_sweep --name faithful_mu_gamma_fine --repeats 50 --reward D --punishment 35 \
    --grid learning.learning_rate=0.97,0.98,0.99,0.995,0.999 \
    --grid learning.discount=0.1,0.2,0.3,0.4 --grid protocol.seed=0,1,2,3
faithful_sweep --name faithful_mu_gamma_mid --repeats 50 --reward D --punishment 35 \
    --grid learning.learning_rate=0.9,0.95,0.97,0.99 --grid learning.discount=0.45,0.5,0.55 \
    --grid protocol.seed=0,1,2,3
faithful_sweep --name faithful_mu_low --repeats 50 --reward D --punishment 35 \
    --grid learning.learning_rate=0.3,0.5,0.7 --grid learning.discount=0,0.2,0.4,0.5 \
    --grid protocol.seed=0,1,2,3
faithful_sweep --name faithful_heldout --repeats 50 --reward D --punishment 35 \
    --grid learning.learning_rate=0.95,0.97,0.99 --grid learning.discount=0.3,0.4,0.5 \
    --grid protocol.seed=4,5,6,7
for reading in learning.bootstrap_at_touch=true learning.update_rule=mean \
        action.smooth_with=intended action.noise_model=per_component \
        paper_arm.touch_detection=swept; do
    faithful_sweep --name "faithful_reading_${reading%%=*}" --repeats 50 --reward D \
        --punishment 35 --grid "$reading" --grid protocol.seed=0,1,2,3,4,5,6,7
done

# Issue 15, the long tail and the path ratio (RESULTS.md, "The long tail and the path ratio"):
# the limit rule with the default learner, then the paper's other mechanisms at μ 1, γ 0, and
# the best setting on five more goals (seeds 0-3 each).
D35=(--repeats 50 --reward D --punishment 35)
SEEDS=(--grid protocol.seed=0,1,2,3)
MU1=(--set learning.learning_rate=1.0 --set learning.discount=0)
BEST=(--repeats 50 --reward D --punishment 100 "${MU1[@]}" --set action.step_length=150
      --set action.smoothing=1.0)
GOALS='paper_arm.target=-0.6,-1.0,-1.2|1.2,-0.8,0.6|-1.0,0.8,0.8|-1.2,-0.6,0.6|0.0,-1.4,0.4'
faithful_sweep --name tail_undo "${D35[@]}" --grid path_limit.undo_failed=true,false "${SEEDS[@]}"
faithful_sweep --name tail_success_factor "${D35[@]}" --grid path_limit.success_factor=1.5,2.0,3.0 \
    "${SEEDS[@]}"
faithful_sweep --name tail_failure_increment "${D35[@]}" \
    --grid path_limit.failure_increment=0,5,100 "${SEEDS[@]}"
faithful_sweep --name tail_keep_decreases "${D35[@]}" \
    --grid path_limit.undo_keeps_decreases=false,true "${SEEDS[@]}"
faithful_sweep --name tail_mu1_undo "${D35[@]}" "${MU1[@]}" --grid path_limit.undo_failed=true,false \
    "${SEEDS[@]}"
faithful_sweep --name tail_keep_decreases_mu1 "${D35[@]}" "${MU1[@]}" \
    --grid path_limit.undo_keeps_decreases=false,true "${SEEDS[@]}"
faithful_sweep --name tail_mu1_mech --repeats 50 --reward D "${MU1[@]}" \
    --set path_limit.undo_failed=false --grid action.step_length=150,400 \
    --grid reward.punishment_max=35,100 --grid action.smoothing=0.6,1.0 "${SEEDS[@]}"
faithful_sweep --name tail_best_undo "${BEST[@]}" --grid path_limit.undo_failed=true "${SEEDS[@]}"
faithful_sweep --name tail_best_faithful --repeats 50 --reward D --punishment 100 \
    --set action.step_length=150 --set action.smoothing=1.0 --set path_limit.undo_failed=false \
    --grid learning.learning_rate=0.97 --grid learning.discount=0.4 "${SEEDS[@]}"
faithful_sweep --name tail_default_goals "${D35[@]}" --grid "$GOALS" "${SEEDS[@]}"
faithful_sweep --name tail_keep_decreases_goals "${D35[@]}" \
    --set path_limit.undo_keeps_decreases=true --grid "$GOALS" "${SEEDS[@]}"
faithful_sweep --name tail_best_goals "${BEST[@]}" --set path_limit.undo_failed=false \
    --grid "$GOALS" "${SEEDS[@]}"
faithful_sweep --name tail_best_undo_goals "${BEST[@]}" --grid "$GOALS" "${SEEDS[@]}"
faithful_sweep --name tail_keep_decreases_best "${BEST[@]}" \
    --grid path_limit.undo_keeps_decreases=true --grid "paper_arm.target=0.3,1.2,0.9|${GOALS#*=}" \
    "${SEEDS[@]}"
faithful_sweep --name tail_best400_goals --repeats 50 --reward D --punishment 100 "${MU1[@]}" \
    --set action.smoothing=1.0 --set path_limit.undo_failed=false --grid "$GOALS" "${SEEDS[@]}"
faithful_sweep --name tail_best_gamma "${BEST[@]}" --set path_limit.undo_failed=false \
    --set learning.learning_rate=1.0 --grid learning.discount=0.2,0.5 \
    --grid 'paper_arm.target=-1.0,0.8,0.8|-1.2,-0.6,0.6' "${SEEDS[@]}"
faithful_sweep --name tail_far_factors --repeats 50 --reward D "${MU1[@]}" \
    --set action.step_length=150 --set paper_arm.target=-1.2,-0.6,0.6 \
    --grid reward.punishment_max=35,100 --grid action.smoothing=0.6,1.0 \
    --grid path_limit.undo_failed=true,false --grid protocol.seed=0,1

# The paper's figures, 50 repeats each, on the default task, with the beyond-paper learner.
for fig in fig6cd combined fig5ab fig6ab fig5cd; do
    sweep --figure "$fig" --repeats 50
done
# Fig. 5 A/B again with recurrence (γ = 0.3): touch-only A can only learn through γ·Q(s').
sweep --name fig5ab_discount0.3 --repeats 50 --set learning.discount=0.3 \
    --vary reward.structure=A,B,C --set reward.slope=0.25 --set reward.punishment_max=0
# D_away's threshold for "moving away" (the paper gives no value), with constraint punishment 35.
sweep --name away_threshold --repeats 20 --set reward.structure=D_away \
    --vary reward.away_threshold=0.02,0.05,0.1
# Step length (the paper gives none; the report's 400 units are the default).
sweep --name step_length --repeats 50 --vary action.step_length=150,250
sweep --name step150_goals_seeds --repeats 50 --set action.step_length=150 \
    --grid "paper_arm.target=0.3,1.2,0.9|-0.6,-1.0,-1.2|1.2,-0.8,0.6" --grid protocol.seed=0,1,2,3
# Other tasks: two more goals and the swapped start/goal.
sweep --name goals --repeats 50 --grid reward.punishment_max=35,100 \
    --grid "paper_arm.target=0.3,1.2,0.9|-0.6,-1.0,-1.2|1.2,-0.8,0.6"
sweep --name swapped --repeats 50 --swap --vary learning.discount=0  # (the default only)
# The open readings of the seed, one at a time from the default.
sweep --name readings --repeats 50 \
    --vary reward.punishment_mode=shared --vary path_limit.undo_failed=false \
    --vary protocol.learn_during_test=false --vary paper_arm.touch_detection=swept \
    --vary action.smooth_with=intended --vary action.noise_model=per_component \
    --vary action.noise_fraction=0 --vary learning.update_rule=mean
# Learning rate and discount.
sweep --name mu_gamma --repeats 20 --grid learning.learning_rate=0.5,0.7,0.9,1.0 \
    --grid learning.discount=0,0.15,0.3
sweep --name mu_gamma_high --repeats 20 --grid learning.learning_rate=0.95,0.99 \
    --grid learning.discount=0,0.05,0.15
sweep --name discount50 --repeats 50 --grid learning.discount=0,0.15,0.3
# The headline over four seeds of 50 repeats: step length 250 or 400, μ 0.9, a hair below 1,
# or 1 (the compiled engine makes 1200 repeats half a minute).
sweep --name seeds --repeats 50 --reward D --punishment 35 \
    --grid action.step_length=250,400 --grid learning.learning_rate=0.9,0.999999,1.0 \
    --grid protocol.seed=0,1,2,3
sweep --name punishment_mu_seeds --repeats 50 --reward D \
    --grid learning.learning_rate=0.9,1.0 --grid reward.punishment_max=0,5,35,100 \
    --grid protocol.seed=0,1,2,3
# "The paper's claims, tested": each with the default learner, then with μ 1, γ 0 (sweep).
for run in faithful_sweep sweep; do
    tag=$([[ $run == sweep ]] && echo _mu1 || echo _default)
    $run --name "claims_variance${tag}" --repeats 50 --reward D --grid reward.punishment_max=0,35
    $run --name "claims_variance${tag}_seeds" --repeats 50 --reward D \
        --grid reward.punishment_max=0,35 --grid protocol.seed=1,2,3
    $run --name "claims_fig6ab${tag}" --repeats 50 --set reward.slope=0.25 \
        --set reward.punishment_max=0 --grid reward.structure=E,D,D_const,D_away
    $run --name "claims_c1c2${tag/_default/}" --repeats 50 --set reward.slope=0.25 \
        --set reward.punishment_max=0 --grid reward.structure=A,B,C1,C2,D
    $run --name "claims_e_gain${tag/_default/}" --repeats 50 --set reward.structure=E \
        --set reward.slope=0.25 --set reward.punishment_max=0 \
        --grid reward.differential_gain=1,2,5,10,20
done
faithful_sweep --name claims_a_gamma --repeats 50 --set reward.structure=A \
    --set reward.punishment_max=0 --grid learning.discount=0,0.3,0.5,0.7,0.9
sweep --name claims_a_gamma_mu1 --repeats 50 --set reward.structure=A \
    --set reward.punishment_max=0 --grid learning.discount=0,0.3,0.5,0.7,0.9
if [[ "${PAPER_ARM_ONLY:-0}" == 1 ]]; then
    echo "reproduce_results: paper-arm sweeps done, in $OUT (not copied to docs/sweeps)"
    exit 0
fi
# The ARMAR-III arm (IK in the loop: about 12 min on 2 cores) and its 3-D hand-path figure.
sweep --name armar3 --repeats 50 --set env=armar3 --vary armar3.limit_punishment_max=35 \
    --vary reward.punishment_max=0 --vary action.step_length=250
"${RL[@]}" experiment --env armar3 --repeats 1 --jobs 1 --trace --quiet "${BEYOND_PAPER[@]}" \
    --out results/armar3_trace.json
"${RL[@]}" plot results/armar3_trace.json --hand-paths --out docs/figures/armar3_paths.png

# Coaching (the report's arena, then 4-D on the paper arm and ARMAR-III) and its figures, with
# the default learner (step 400, μ 0.97, γ 0.4), the learner by reward D and then by touch only.
"${RL[@]}" coach-experiment --repeats 50 --jobs "$JOBS" --quiet --out results/coach_arena.json
"${RL[@]}" coach-experiment --env paper-arm --repeats 50 --jobs "$JOBS" --quiet \
    --out results/coach_paper_arm.json
"${RL[@]}" coach-experiment --env armar3 --repeats 20 --jobs "$JOBS" --quiet \
    --out results/coach_armar3.json
"${RL[@]}" coach-experiment --repeats 50 --jobs "$JOBS" --quiet --release-reward A \
    --out results/coach_arena_releaseA.json
"${RL[@]}" coach-experiment --env paper-arm --repeats 50 --jobs "$JOBS" --quiet --release-reward A \
    --out results/coach_paper_arm_releaseA.json
"${RL[@]}" coach-experiment --env armar3 --repeats 20 --jobs "$JOBS" --quiet --release-reward A \
    --out results/coach_armar3_releaseA.json
# The arena's open readings.
"${RL[@]}" coach-experiment --repeats 50 --jobs "$JOBS" --quiet --set coaching.punish_units=teacher \
    --variant euclidean --variant directional --variant no_recurrence \
    --out results/coach_arena_teacher_units.json
"${RL[@]}" coach-experiment --repeats 50 --jobs "$JOBS" --quiet \
    --set coaching.no_recurrence_p=directional --variant no_recurrence \
    --out results/coach_arena_norec_directional.json
"${RL[@]}" coach-experiment --repeats 50 --jobs "$JOBS" --quiet --set coaching.coached_discount=0.9 \
    --variant euclidean --variant directional --out results/coach_arena_gamma09.json
# The same on both arms with the fast learner beyond the paper (step 400, μ 1, γ 0).
"${RL[@]}" coach-experiment --env paper-arm --repeats 50 --jobs "$JOBS" --quiet \
    "${BEYOND_PAPER[@]}" --out results/coach_paper_arm_fast.json
"${RL[@]}" coach-experiment --env armar3 --repeats 20 --jobs "$JOBS" --quiet \
    "${BEYOND_PAPER[@]}" --out results/coach_armar3_fast.json
# Touch only after the release with the learner of the coaching results until 2026-12-18
# (μ 0.9; γ 0, then γ 0.9; step 250 on the 4-D arms).
SLOW_ARENA=(--set learning.learning_rate=0.9)
SLOW_ARM=(--set action.step_length=250 --set learning.learning_rate=0.9)
touch_only_slow() {  # γ, its file tag, the arena's repeats
    "${RL[@]}" coach-experiment --repeats "$3" --jobs "$JOBS" --quiet --release-reward A \
        "${SLOW_ARENA[@]}" --set learning.discount="$1" --out "results/coach_arena_releaseA_$2.json"
    "${RL[@]}" coach-experiment --env paper-arm --repeats 10 --jobs "$JOBS" --quiet --release-reward A \
        "${SLOW_ARM[@]}" --set learning.discount="$1" --out "results/coach_paper_arm_releaseA_$2.json"
    "${RL[@]}" coach-experiment --env armar3 --repeats 5 --jobs "$JOBS" --quiet --release-reward A \
        "${SLOW_ARM[@]}" --set learning.discount="$1" --out "results/coach_armar3_releaseA_$2.json"
}
touch_only_slow 0 gamma0 20
touch_only_slow 0.9 gamma09 50
# (docs/sweeps/coach_*.json hold these results' config and summary, without the runs.)
"${RL[@]}" plot results/coach_arena.json --out docs/figures/coach_summary.png
"${RL[@]}" coach-figures --seed 0 --out docs/figures/

# The index files (summaries and the command, no per-trial runs) are what the docs quote.
mkdir -p docs/sweeps
cp "$OUT"/*.json docs/sweeps/

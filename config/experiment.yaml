# reach-rl experiment defaults: one section per config dataclass, one key per
# field (reach_rl_ros/config/components.py documents each). Regenerate with
#   python -m reach_rl_ros.cli defaults > config/experiment.yaml
env: paper-arm
kernels:
  count: 10000
  diameter_min: 1382.0
  diameter_max: 3358.0
  space_size: 10000.0
  cell_size: 2000.0
  index: grid
  activation: binary
  sigma: 283.0
  amplitude: 2.5
action:
  step_length: 400.0
  smoothing: 0.6
  noise_fraction: 0.07
  noise_model: isotropic
  smooth_with: executed
  max_retries: 1000
learning:
  learning_rate: 0.97
  discount: 0.4
  update_rule: per_kernel
  bootstrap_at_touch: false
reward:
  structure: D
  slope: 0.25
  distance_offset: 3.0
  touch_reward: 1.0
  touch_bonus: true
  constant_reward: 0.3
  away_threshold: 0.0
  differential_gain: 5.0
  punishment_max: 35.0
  punishment_zone: 0.05
  punishment_mode: per_angle
path_limit:
  initial: 1000
  success_factor: 2.5
  failure_increment: 20
  undo_failed: true
  undo_keeps_decreases: false
  fixed: false
paper_arm:
  segment_lengths:
  - 1.0
  - 1.0
  start_deg:
  - 200.0
  - 200.0
  - 200.0
  - 200.0
  target:
  - 0.3
  - 1.2
  - 0.9
  target_radius: 0.42
  touch_detection: endpoint
armar3:
  side: right
  urdf: ''
  low_deg:
  - 0.0
  - -30.0
  - 0.0
  - -120.0
  high_deg:
  - 120.0
  - 180.0
  - 180.0
  - 180.0
  start_deg:
  - 15.0
  - 75.0
  - 90.0
  - 0.0
  target:
  - 0.62
  - -0.3
  - 1.4
  target_radius: 0.08
  held_joints_deg:
  - 0.0
  - 0.0
  - 0.0
  touch_detection: endpoint
  limit_punishment_max: 0.0
  limit_zone: 0.05
arena:
  start:
  - 1000.0
  - 5000.0
  goal_centre:
  - 7500.0
  - 7500.0
  goal_side: 1000.0
  units_per_length: 2500.0
protocol:
  train_trials: 20
  test_trials: 100
  repeats: 50
  seed: 0
  learn_during_test: true
  engine: auto

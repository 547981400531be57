# learner node parameters at their defaults (reach_rl_ros.config.nodes.LearnerNodeConfig).
# Regenerate with
#   python -m reach_rl_ros.config.params_file learner > config/learner.yaml
# Keyed /** so that it applies under any namespace and node name: give it to the
# learner node alone (--params-file, or parameters= of a launch file's Node).
/**:
  ros__parameters:
    # Seed of the kernel layout and the random stream; range [0, 2147483647]; read-only at run time
    seed: 0
    # learn | exploit | idle
    mode: "learn"
    # per_target: the paper's learner, its own weights per target (from zero for a new one); field:
    # one field over (posture, target) for every target, so a target never seen starts from what was
    # learned for the others; read-only at run time
    target_mode: "per_target"
    # Frame target_pose must be given in (hand_pose's)
    base_frame: "base_link"
    # target_pose and hand_pose positions farther than this from the base_frame origin (m) are
    # dropped with a warning; range [0.01, 1000.0]
    workspace_radius_m: 3.0
    # Shoulder centre in base_frame (m): a target farther than arm_reach_m from it is warned about
    # as unreachable (and still learned for); each value in [-10.0, 10.0]
    shoulder_position: [0.123, -0.232, 1.375]
    # Longest shoulder-to-hand distance of the arm (m; the coach's upper_arm_length +
    # forearm_length); 0: no reachability warning; range [0.0, 100.0]
    arm_reach_m: 0.6807
    # Lower bounds of the four arm parameters (degrees), mapped onto kernel unit 0; each value in
    # [-360.0, 360.0]; read-only at run time
    low_deg: [0.0, -30.0, 0.0, -120.0]
    # Upper bounds of the four arm parameters (degrees), mapped onto kernel unit 10000; each value
    # in [-360.0, 360.0]; read-only at run time
    high_deg: [120.0, 180.0, 180.0, 180.0]
    # Posture every trial starts from (degrees); each value in [-360.0, 360.0]
    start_deg: [15.0, 75.0, 90.0, 0.0]
    # Radius of the target sphere (m); range [0.0001, 10.0]
    target_radius: 0.08
    # Targets closer than this (m, per axis after rounding) count as the same target; another one
    # starts learning with its own weights; range [1e-06, 10.0]
    target_resolution: 0.01
    # Trials per target, then the learner stops; 0: no limit; range [0, 1000000]
    max_trials: 0
    # Longest wait for a state that changes, after a command or the arm's last motion (s, in the
    # states' stamps); then the latest state counts (an arm that never moved: a retry). A slow arm
    # in motion does not time out; range [0.01, 600.0]
    step_timeout_s: 2.0
    # An arm that moved and then stood still for this long (s, in its states' stamps) stopped short
    # of the command (once the kinematics node has echoed an arrival: step_timeout_s, as a pause of
    # its stream is no stall); the refusal echo is faster, this is for arms that stall; range [0.0,
    # 60.0]
    settle_time_s: 0.5
    # A command counts as reached within this (degrees, every parameter), once the arm is at rest
    # there; range [1e-06, 90.0]
    reach_tolerance_deg: 0.5
    # Two successive states closer than this (degrees, every parameter) mean the arm is at rest;
    # above the encoders' noise on a real arm; range [0.0, 10.0]
    still_tolerance_deg: 0.01
    # Folder of every weights file of this learner (created on the first save); empty: <ROS_HOME or
    # ~/.ros>/reach_rl_ros/<node namespace>/<node name>, e.g. ~/.ros/reach_rl_ros/learner, so two
    # learners never share a file by default; read-only at run time
    weights_dir: ""
    # Weights file of the save and load services: a plain file name in weights_dir (no path
    # separators, no '..'); a symlink out of weights_dir is refused
    weights_file: "reach_rl_weights.npz"
    # Load weights_file at startup when it exists (resume)
    load_on_start: true
    # Save weights_file after every trial
    autosave: true
    # Targets whose weights stay in memory (the current one included; about 640 KiB each with 10000
    # kernels); the least recently used others are written to weights_dir/evicted and read back when
    # their target returns; range [1, 100000]
    max_targets: 64
    # Publish learner/vector_field every this many trials; 0: never; range [0, 1000000]
    vector_field_every: 1
    # range [1, 1000000]; read-only at run time
    kernels.count: 10000
    # range [0.0, 100000.0]; read-only at run time
    kernels.diameter_min: 1382.0
    # range [0.0, 100000.0]; read-only at run time
    kernels.diameter_max: 3358.0
    # range [0.0, 100000.0]; read-only at run time
    kernels.space_size: 10000.0
    # Edge of the grid cells used to find active kernels without testing all of them; range [0.0,
    # 100000.0]; read-only at run time
    kernels.cell_size: 2000.0
    # grid: the cell index; brute_force: test every kernel (the reference; same results); read-only
    # at run time
    kernels.index: "grid"
    # binary: a kernel fires inside its sphere (the paper); gaussian: it fires at random with
    # probability min(1, A·exp(−δ²/2σ²)) of the distance δ to its centre (the report); read-only at
    # run time
    kernels.activation: "binary"
    # σ of the gaussian activation (kernel units); range [0.0, 100000.0]; read-only at run time
    kernels.sigma: 283.0
    # A of the gaussian activation; range [0.0, 1000.0]; read-only at run time
    kernels.amplitude: 2.5
    # Length of the normalised step in kernel units (on the paper arm 400 units = 14.4°); range
    # [0.0, 10000.0]
    action.step_length: 400.0
    # c of eq. 4: weight of the current step against the previous one; range [0.0, 1.0]
    action.smoothing: 0.6
    # range [0.0, 1.0]
    action.noise_fraction: 0.07
    # isotropic: Gaussian vector whose mean norm is noise_fraction of the step; per_component: each
    # component gets noise_fraction of its own amplitude
    action.noise_model: "isotropic"
    # Which step eq. 4 remembers: the executed one (after noise and retry) or the intended one
    action.smooth_with: "executed"
    # range [1, 1000000]
    action.max_retries: 1000
    # μ of eq. 5, which asks for μ < 1; at 1 each taken unit becomes its latest target; range [0.0,
    # 1.0]
    learning.learning_rate: 0.97
    # γ of eq. 5 (γ < 1): the weight of Q(s′) of the unit that drove each angle; range [0.0, 1.0]
    learning.discount: 0.4
    # per_kernel: eq. 5 as printed (each active kernel moves by its own θᵏ); mean: every active
    # kernel moves by the error of the mean Q(s) (linear-FA gradient)
    learning.update_rule: "per_kernel"
    # Whether the touching step still adds γ·Q(s′); off treats the touch as terminal
    learning.bootstrap_at_touch: false
    reward.structure: "D"
    # Distance reward r = slope·max(0, distance_offset − x); Fig. 5's values fix the offset 3; range
    # [0.0, 1000.0]
    reward.slope: 0.25
    # range [0.0, 100.0]
    reward.distance_offset: 3.0
    # range [0.0, 1000.0]
    reward.touch_reward: 1.0
    # Whether touching pays touch_reward (off: the structure's own reward, Fig. 5 C's first column).
    # Structure B never pays it
    reward.touch_bonus: true
    # The reward of every approaching step in the D_const variant; range [0.0, 1000.0]
    reward.constant_reward: 0.3
    # D_away punishes a step that increases the distance by more than this; range [0.0, 100.0]
    reward.away_threshold: 0.0
    # E: r = clip(gain·(x − x′)/x₀, 0, 1), x₀ the start distance; range [0.0, 1000.0]
    reward.differential_gain: 5.0
    # Constraint punishment at a border (0 switches it off); the paper uses 1–100; range [0.0,
    # 1000.0]
    reward.punishment_max: 35.0
    # Fraction of the field width from a border at which the punishment starts (1/20); range [0.0,
    # 0.5]
    reward.punishment_zone: 0.05
    # per_angle: each angle's units get r − p_j for its own border; shared: all get r − max p_j
    reward.punishment_mode: "per_angle"
    # range [1, 1000000]
    path_limit.initial: 1000
    # range [1.0, 100.0]
    path_limit.success_factor: 2.5
    # range [0, 1000000]
    path_limit.failure_increment: 20
    path_limit.undo_failed: true
    # Ours, not the paper's: the undo of a failed trial restores only the weights the trial raised
    # and keeps those it lowered, so a failure still remembers which steps did not pay (a loop's
    # units are not raised for good). Acts only with ``undo_failed``
    path_limit.undo_keeps_decreases: false
    # Keep the limit at ``initial`` (the coaching report's 300-step trials) instead of eq. 7
    path_limit.fixed: false
    # euclidean | directional | no_recurrence: the report's coaching rules (eq. 8 with one p for all
    # directions, eq. 8 per direction, eq. 9 without recurrence)
    coaching.variant: "directional"
    # Coached trials per target, then the learner learns alone; range [1, 1000000]
    coaching.trials: 20
    # γ of eq. 8 while coached; range [0.0, 1.0]
    coaching.discount: 0.5
    # Punishment eq. 9 uses: euclidean | directional
    coaching.no_recurrence_p: "euclidean"
    # Units that learn: virtual (along the learner's own step) | teacher (along the coach's)
    coaching.punish_units: "virtual"
    # On leaving coached mode turn negative weights positive by swapping increase/decrease (the
    # policy stays)
    coaching.flip_at_release: true
    # Longest coached trial (steps); a coach that does not lead to the target ends the trial here;
    # range [1, 1000000]
    coaching.max_steps: 100
    # Longest wait for a coach_command for the current state (s); then the coach counts as missing:
    # the learner reports it and learns alone (ordinary rule); range [0.001, 60.0]
    coaching.coach_timeout_s: 0.5
    # The learner takes over in the same trial (ordinary rule, to the touch or the path-length
    # limit; the coached learning kept) once the coach's step is shorter than this share of the step
    # length (it arrived at its posture short of the target) or it led max_steps steps; 0: the
    # report's, the coach leads to the end (max_steps ends the trial; 0.05 with target_mode field:
    # docs/DECISIONS.md); range [0.0, 1.0]
    coaching.hand_over_below: 0.0
    # Kernels of the field over (posture, target); memory is 80 bytes a kernel whatever the number
    # of targets; range [1, 1000000]; read-only at run time
    target_field.count: 100000
    # Smallest kernel diameter (units, in 4 + 3 dimensions); range [0.0, 100000.0]; read-only at run
    # time
    target_field.diameter_min: 4000.0
    # Largest kernel diameter (units); range [0.0, 100000.0]; read-only at run time
    target_field.diameter_max: 7000.0
    # Lower corner of the box of targets in base_frame (m), mapped onto the field's target axes (a
    # target outside it is learned with less help); each value in [-10.0, 10.0]; read-only at run
    # time
    target_field.box_low: [-0.544, -0.922, 0.671]
    # Upper corner of that box (m); each value in [-10.0, 10.0]; read-only at run time
    target_field.box_high: [0.818, 0.128, 1.888]
    # In coached mode the coach leads a target only where less than this share of the field's
    # kernels active at the start posture and that target hold learning (the field does not know the
    # way from the start yet); 0: the coach never leads; range [0.0, 1.0]
    target_field.coach_below_familiarity: 0.5
    # A target's first trial is led by the memory of postures where it knows a way there: to the
    # remembered posture nearest the start that touched it, or first to the one it plans
    # (memory_plans); it leads as a coach would, and the learner takes over where the arm arrives
    # without touching or is refused; false: the field alone (coached mode's coach where it may
    # lead)
    target_field.memory_leads: true
    # The memory plans a posture nearer the start from one hand model fitted to the postures it
    # remembers (a polynomial in the four parameters; the joint limits it meets as refusals), and
    # leads there first (on to the remembered touching posture where the arm refuses it or arrives
    # without a touch); it plans also for a target no remembered posture touched, from the
    # remembered hand nearest it (within 2 target radii); false: straight to a remembered touching
    # posture only
    target_field.memory_plans: true
    # Cell of the memory of postures (m): per cell of the target box the posture nearest the start
    # that put the hand there (64 bytes a cell, fixed: 14 MB with the packaged box); range [0.01,
    # 1.0]; read-only at run time
    target_field.memory_cell_m: 0.02

# coach node parameters at their defaults (reach_rl_ros.config.nodes.CoachNodeConfig).
# Regenerate with
#   python -m reach_rl_ros.config.params_file coach > config/coach.yaml
# Keyed /** so that it applies under any namespace and node name: give it to the
# coach node alone (--params-file, or parameters= of a launch file's Node).
/**:
  ros__parameters:
    # natural_posture (steps toward the Soechting–Flanders posture for the target) | policy (a
    # weights file saved by an earlier learning run)
    source: "natural_posture"
    # Folder of the policy source's weights file; empty: <ROS_HOME or ~/.ros>/reach_rl_ros/<node
    # namespace>/<node name>, e.g. ~/.ros/reach_rl_ros/coach
    weights_dir: ""
    # Weights file of the policy source (the learner node writes one): a plain file name in
    # weights_dir (no path separators, no '..')
    weights_file: "reach_rl_teacher.npz"
    # Seed of the policy's random choices (where it knows no direction); range [0, 2147483647];
    # read-only at run time
    seed: 0
    # Frame target_pose must be given in
    base_frame: "base_link"
    # target_pose positions farther than this from the base_frame origin (m) are dropped with a
    # warning; range [0.01, 1000.0]
    workspace_radius_m: 3.0
    # The learner's lower parameter bounds (degrees; kernel unit 0); each value in [-360.0, 360.0]
    low_deg: [0.0, -30.0, 0.0, -120.0]
    # The learner's upper parameter bounds (degrees; kernel unit 10000); each value in [-360.0,
    # 360.0]
    high_deg: [120.0, 180.0, 180.0, 180.0]
    # Length of the coach's step in kernel units (the learner's action.step_length); range [0.0,
    # 10000.0]
    step_length: 400.0
    # The learner's target_resolution (m): the policy's weights for a target are looked up by the
    # same rounding; range [1e-06, 10.0]
    target_resolution: 0.01
    # A state that differs from the last coached one by more than this (degrees, any parameter) is
    # new and gets a coach_command at once; range [0.0, 90.0]
    new_state_deg: 0.01
    # A state that stays gets its coach_command again after this long (s), so a learner that starts
    # a trial there is not left waiting; range [0.001, 60.0]
    republish_s: 0.2
    # Shoulder centre in base_frame (m), the origin of the natural posture's target direction; each
    # value in [-10.0, 10.0]
    shoulder_position: [0.123, -0.232, 1.375]
    # Shoulder frame x (outward) as a unit vector in base_frame; each value in [-1.0, 1.0]
    lateral_axis: [0.0, -1.0, 0.0]
    # Shoulder frame y (forward) as a unit vector in base_frame; each value in [-1.0, 1.0]
    forward_axis: [1.0, 0.0, 0.0]
    # Shoulder frame z (up) as a unit vector in base_frame; each value in [-1.0, 1.0]
    up_axis: [0.0, 0.0, 1.0]
    # Shoulder to elbow (m); range [0.001, 10.0]
    upper_arm_length: 0.3106
    # Elbow to hand (m), along the forearm; range [0.001, 10.0]
    forearm_length: 0.3701
    # Arm scale of the Soechting–Flanders regression (its distances are a human arm's); 0: the scale
    # whose posture puts the modelled hand nearest the target; range [0.0, 100.0]
    posture_scale: 0.0

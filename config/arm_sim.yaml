# arm_sim node parameters at their defaults (reach_rl_ros.config.nodes.ArmSimConfig).
# Regenerate with
#   python -m reach_rl_ros.config.params_file arm_sim > config/arm_sim.yaml
# Keyed /** so that it applies under any namespace and node name: give it to the
# arm_sim node alone (--params-file, or parameters= of a launch file's Node).
/**:
  ros__parameters:
    # URDF file of the robot; empty: the packaged ARMAR-III model; read-only at run time
    urdf_path: ""
    # URDF XML of the robot; wins over urdf_path when set; read-only at run time
    robot_description: ""
    # Joints commanded by forward_position_controller/commands, in the order of its values (like
    # forward_position_controller's joints parameter); read-only at run time
    joints:
      - "right_shoulder_1_joint"
      - "right_shoulder_2_joint"
      - "right_upperarm_joint"
      - "right_elbow_joint"
      - "right_underarm_joint"
      - "right_wrist_1_joint"
      - "right_wrist_2_joint"
    # joint_states publishing rate (Hz); range [1.0, 1000.0]
    rate_hz: 100.0
    # Top joint speed (rad/s) on the way to a command, below the URDF velocity limits; 0: the URDF
    # velocity limits alone; range [0.0, 100.0]
    max_joint_speed: 0.0
    # Simulation only, never for a real arm: commands are reached at once, ignoring the URDF
    # velocity limits and max_joint_speed
    instant_motion_simulation_only: false
    # Publish /clock (rosgraph_msgs/Clock; sim time starting at the wall time of start) and run the
    # motion in it; give every node use_sim_time:=true; read-only at run time
    publish_clock: false
    # With publish_clock: sim seconds per wall second (e.g. 10: ten times faster); range [0.01,
    # 1000.0]
    real_time_factor: 1.0
    # With publish_clock: /clock messages per wall second (each advances sim time by
    # real_time_factor / clock_rate_hz); range [1.0, 10000.0]
    clock_rate_hz: 1000.0
    # Publish joint_states right after a command, so a listener need not wait for the timer
    publish_on_command: true
    # Start posture (degrees), one value per movable URDF joint in URDF order; empty: all zero
    # (clamped to the limits); each value in [-360.0, 360.0]; read-only at run time
    initial_positions_deg: []

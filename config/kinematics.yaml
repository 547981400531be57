# kinematics node parameters at their defaults (reach_rl_ros.config.nodes.KinematicsNodeConfig).
# Regenerate with
#   python -m reach_rl_ros.config.params_file kinematics > config/kinematics.yaml
# Keyed /** so that it applies under any namespace and node name: give it to the
# kinematics node alone (--params-file, or parameters= of a launch file's Node).
/**:
  ros__parameters:
    # URDF file of the robot; empty: the packaged ARMAR-III model; read-only at run time
    urdf_path: ""
    # URDF XML of the robot; wins over urdf_path when set; read-only at run time
    robot_description: ""
    # Publish the URDF the node runs with on robot_description (transient local, as
    # robot_state_publisher does; false where robot_state_publisher runs); read-only at run time
    publish_robot_description: true
    # Yaws on arm_parameter_states are unwrapped to within 180° of this posture's yaws (degrees; the
    # centres of the learner's default bounds; elevations are unused); each value in [-720.0, 720.0]
    yaw_reference_deg: [60.0, 75.0, 90.0, 30.0]
    # Commands move no joint faster than its URDF velocity limit times this; range [0.001, 1.0]
    velocity_scale: 1.0
    # forward_position: commands per second on the way to an IK result (node clock: sim time under
    # use_sim_time); range [1.0, 1000.0]
    command_rate_hz: 100.0
    # forward_position: a stream of position steps on forward_position_controller/commands;
    # joint_trajectory: one trajectory_msgs/JointTrajectory per IK result on
    # joint_trajectory_controller/joint_trajectory (time_from_start from the same limits)
    command_interface: "forward_position"
    # The arm has arrived at a command's goal when, the whole stream sent, every joint is at it, or
    # within this of it (degrees) for 3 joint states in a row; then the command is echoed on
    # arm_parameter_command_reached; range [1e-06, 10.0]
    arrival_tolerance_deg: 0.01
    # The arm's 7 joints (3 shoulder, 2 elbow, 2 wrist); also the order of
    # forward_position_controller/commands; read-only at run time
    joints:
      - "right_shoulder_1_joint"
      - "right_shoulder_2_joint"
      - "right_upperarm_joint"
      - "right_elbow_joint"
      - "right_underarm_joint"
      - "right_wrist_1_joint"
      - "right_wrist_2_joint"
    # Frame of hand_pose and of the axes below
    base_frame: "base_link"
    # Shoulder centre (origin of the arm parameters)
    shoulder_frame: "right_shoulder"
    # Elbow centre
    elbow_frame: "right_elbow"
    # Wrist centre
    wrist_frame: "right_wrist_center"
    # Tool centre point: the hand of hand_pose
    tcp_frame: "right_tcp"
    # Shoulder frame x (outward) as a unit vector in base_frame; each value in [-1.0, 1.0]
    lateral_axis: [0.0, -1.0, 0.0]
    # Shoulder frame y (forward) as a unit vector in base_frame; each value in [-1.0, 1.0]
    forward_axis: [1.0, 0.0, 0.0]
    # Shoulder frame z (up) as a unit vector in base_frame; each value in [-1.0, 1.0]
    up_axis: [0.0, 0.0, 1.0]
    # Forearm roll and the two wrist joints (degrees), held during IK; each value in [-360.0, 360.0]
    held_joints_deg: [0.0, 0.0, 0.0]
    # The damped least-squares iteration stops when elbow and wrist are this close; range [0.0, 1.0]
    ik_tolerance_m: 1.0e-09
    # A solution farther than this from the requested elbow/wrist points is unreachable; range [0.0,
    # 1.0]
    reach_tolerance_m: 1.0e-05
    # Iteration budget of the IK from the warm-start seed; range [1, 1000]
    ik_max_iterations: 60
    # Levenberg damping λ (metres): keeps steps finite near singular postures; range [0.0, 1.0]
    ik_damping: 0.0001

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>reach_rl_ros</name>
  <version>0.1.0</version>
  <description>
    Reinforcement learning of arm reaching in a continuous four-parameter arm space
    (Soechting-Flanders upper-arm and forearm elevation and yaw) with receptive-field
    populations, shaped rewards and optional coaching. Provides ROS 2 nodes (learner,
    kinematics via Pinocchio, coach, arm simulator), ROS-free experiment protocols and
    plotting through the reach-rl command.
  </description>
  <maintainer email="reach-rl-ros@example.org">reach_rl_ros team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- launch/reach.launch.py: the launch system, robot_state_publisher and RViz -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- numba (optional, pip install numba): the compiled engine, reach_rl_ros/learners/compiled.py -->
  <!-- gymnasium (pip install gymnasium): the Gymnasium envs, reach_rl_ros/gym/; optional for ROS use -->
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

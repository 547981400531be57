"""Start the reaching graph on a real ROS 2 install: arm_sim, kinematics, learner (and coach),
robot_state_publisher and, if asked, RViz.

    ros2 launch reach_rl_ros reach.launch.py                # simulated ARMAR-III arm
    ros2 launch reach_rl_ros reach.launch.py use_sim:=false # a real arm publishes joint_states
    ros2 launch reach_rl_ros reach.launch.py use_coach:=true learner_mode:=coached
    ros2 launch reach_rl_ros reach.launch.py use_rviz:=true # robot, TF, target, hand path
    ros2 launch reach_rl_ros reach.launch.py namespace:=robot1  # one of several robots
    ros2 launch reach_rl_ros reach.launch.py use_sim_time:=true real_time_factor:=10
                                                            # fast simulation: arm_sim is the clock

Each node reads its own YAML from the package's config/ folder, the same files the nodes use
when started alone with `ros2 run reach_rl_ros <node> --ros-args --params-file ...`; they are
keyed `/**`, so they hold under any `namespace`. Every node gets `namespace` and
`use_sim_time`; with `use_sim_time:=true` and `use_sim:=true`, arm_sim publishes /clock at
`real_time_factor` (the arm at its URDF velocity limits in sim time, so learning in
simulation runs that much faster with the same safe params). robot_state_publisher
publishes robot_description (the packaged URDF's text) and the TF of joint_states, so the
kinematics node does not publish robot_description here (`publish_robot_description:
false`); RViz reads rviz/reach.rviz, whose topics are relative: it shows the robot of its
own namespace. This file needs the `launch` and `launch_ros`
packages, which a full ROS 2 install has; everything it starts is tested without them (test/).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    share = get_package_share_directory('reach_rl_ros')
    config = os.path.join(share, 'config')
    with open(os.path.join(share, 'urdf', 'armar3.urdf'), encoding='utf-8') as urdf:
        robot_description = urdf.read()
    use_sim = LaunchConfiguration('use_sim')
    use_coach = LaunchConfiguration('use_coach')
    use_rviz = LaunchConfiguration('use_rviz')
    namespace = LaunchConfiguration('namespace')
    use_sim_time = {'use_sim_time': ParameterValue(LaunchConfiguration('use_sim_time'),
                                                   value_type=bool)}
    joint_states = [('joint_states', LaunchConfiguration('joint_states_topic'))]
    return LaunchDescription([
        DeclareLaunchArgument('use_sim', default_value='true',
                              description='start arm_sim in place of a real arm'),
        DeclareLaunchArgument('use_coach', default_value='false',
                              description='start the coach (natural-posture teacher by default)'),
        DeclareLaunchArgument('learner_mode', default_value='learn',
                              description='learn | exploit | idle | coached'),
        DeclareLaunchArgument('use_rviz', default_value='false',
                              description='start RViz with rviz/reach.rviz'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node (e.g. robot1)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='every node follows /clock'),
        DeclareLaunchArgument('real_time_factor', default_value='1.0',
                              description='with use_sim_time and use_sim: sim seconds per '
                                          'wall second of the /clock arm_sim publishes'),
        DeclareLaunchArgument('joint_states_topic', default_value='joint_states',
                              description="the arm's sensor_msgs/JointState topic"),
        Node(package='reach_rl_ros', executable='arm_sim', name='arm_sim', output='screen',
             namespace=namespace, remappings=joint_states,
             parameters=[os.path.join(config, 'arm_sim.yaml'), use_sim_time,
                         {'publish_clock': ParameterValue(LaunchConfiguration('use_sim_time'),
                                                          value_type=bool),
                          'real_time_factor': ParameterValue(
                              LaunchConfiguration('real_time_factor'), value_type=float)}],
             condition=IfCondition(use_sim)),
        Node(package='reach_rl_ros', executable='kinematics', name='kinematics',
             output='screen', namespace=namespace, remappings=joint_states,
             parameters=[os.path.join(config, 'kinematics.yaml'), use_sim_time,
                         {'publish_robot_description': False}]),
        Node(package='reach_rl_ros', executable='learner', name='learner', output='screen',
             namespace=namespace,
             parameters=[os.path.join(config, 'learner.yaml'), use_sim_time,
                         {'mode': LaunchConfiguration('learner_mode')}]),
        Node(package='reach_rl_ros', executable='coach', name='coach', output='screen',
             namespace=namespace,
             parameters=[os.path.join(config, 'coach.yaml'), use_sim_time],
             condition=IfCondition(use_coach)),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             name='robot_state_publisher', output='screen', namespace=namespace,
             remappings=joint_states,
             parameters=[{'robot_description': ParameterValue(robot_description,
                                                              value_type=str)},
                         use_sim_time]),
        Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
             namespace=namespace,
             arguments=['-d', os.path.join(share, 'rviz', 'reach.rviz')],
             parameters=[use_sim_time], condition=IfCondition(use_rviz)),
    ])

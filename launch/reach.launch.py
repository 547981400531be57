"""Start the reaching graph on a real ROS 2 install: arm_sim, kinematics, learner (and coach).

    ros2 launch reach_rl_ros reach.launch.py                # simulated ARMAR-III arm
    ros2 launch reach_rl_ros reach.launch.py use_sim:=false # a real arm publishes joint_states
    ros2 launch reach_rl_ros reach.launch.py use_coach:=true learner_mode:=coached

Each node reads its own YAML from the package's config/ folder, the same files the nodes use
when started alone with `ros2 run reach_rl_ros <node> --ros-args --params-file ...`. This file
needs the `launch` and `launch_ros` packages, which a full ROS 2 install has; everything it
starts is tested without them (test/).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    share = get_package_share_directory('reach_rl_ros')
    config = os.path.join(share, 'config')
    use_sim = LaunchConfiguration('use_sim')
    use_coach = LaunchConfiguration('use_coach')
    return LaunchDescription([
        DeclareLaunchArgument('use_sim', default_value='true',
                              description='start arm_sim in place of a real arm'),
        DeclareLaunchArgument('use_coach', default_value='false',
                              description='start the coach (natural-posture teacher by default)'),
        DeclareLaunchArgument('learner_mode', default_value='learn',
                              description='learn | exploit | idle | coached'),
        Node(package='reach_rl_ros', executable='arm_sim', name='arm_sim', output='screen',
             parameters=[os.path.join(config, 'arm_sim.yaml')], condition=IfCondition(use_sim)),
        Node(package='reach_rl_ros', executable='kinematics', name='kinematics',
             output='screen', parameters=[os.path.join(config, 'kinematics.yaml')]),
        Node(package='reach_rl_ros', executable='learner', name='learner', output='screen',
             parameters=[os.path.join(config, 'learner.yaml'),
                         {'mode': LaunchConfiguration('learner_mode')}]),
        Node(package='reach_rl_ros', executable='coach', name='coach', output='screen',
             parameters=[os.path.join(config, 'coach.yaml')], condition=IfCondition(use_coach)),
    ])

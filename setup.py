"""ament_python package definition for reach_rl_ros (built by colcon, or by pip for development).

Runtime dependencies are listed in package.xml (for rosdep) and requirements.txt (for pip);
install_requires stays at setuptools only, as is usual for ROS 2 Python packages. The one extra,
``peers``, is for bench/peers alone (Stable-Baselines3 and torch, several GB with PyPI's CUDA
wheels): ``pip install -e '.[peers]'`` in a separate venv; the main install and CI never need it.
"""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'reach_rl_ros'


def _files(pattern):
    """Regular files matching ``pattern``; an empty list if the folder is empty or absent."""
    return sorted(path for path in glob(pattern) if os.path.isfile(path))


data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
    ('share/' + package_name, ['package.xml']),
]
for folder, pattern in (('launch', 'launch/*.py'),
                        ('config', 'config/*.yaml'),
                        ('urdf', 'urdf/*'),
                        ('rviz', 'rviz/*.rviz')):
    files = _files(pattern)
    if files:
        data_files.append((os.path.join('share', package_name, folder), files))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    data_files=data_files,
    install_requires=['setuptools'],
    extras_require={'peers': ['stable-baselines3>=2.3', 'torch>=2.3']},
    zip_safe=True,
    maintainer='reach_rl_ros team',
    maintainer_email='reach-rl-ros@example.org',
    description='Reinforcement learning of arm reaching with receptive-field populations, '
                'shaped rewards, coaching and ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'reach-rl = reach_rl_ros.cli:main',
            'arm_sim = reach_rl_ros.nodes.arm_sim:main',
            'kinematics = reach_rl_ros.nodes.kinematics_node:main',
            'learner = reach_rl_ros.nodes.learner_node:main',
            'coach = reach_rl_ros.nodes.coach_node:main',
        ],
    },
)

"""reach_rl_ros: learning to reach with kernel-based Q-learning, as ROS 2 nodes and experiments.

Importing the package registers its Gymnasium environments (``reach_rl_ros/PaperArm-v0``,
``reach_rl_ros/Armar3Reach-v0``, ``reach_rl_ros/Arena2D-v0``) where gymnasium is installed;
without it everything else works as before.
"""

try:
    from reach_rl_ros.gym.registration import register_envs
except ImportError as exc:  # gymnasium missing: no envs to register
    if (exc.name or "").startswith("reach_rl_ros"):
        raise
else:
    register_envs()

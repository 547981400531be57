"""The Gymnasium ids of the project's tasks, registered when ``reach_rl_ros`` is imported.

Gymnasium 1.x no longer loads ``gymnasium.envs`` entry points, so registration happens on
``import reach_rl_ros`` (the package's ``__init__``), or explicitly through
``gymnasium.make("reach_rl_ros.gym.registration:reach_rl_ros/PaperArm-v0")``, Gymnasium's
``module:id`` form. Only gymnasium is imported here; the envs load when one is made.
"""

from __future__ import annotations

import gymnasium

MAX_EPISODE_STEPS = 1000
"""The protocol's first-trial limit (``path_limit.initial``); the kernel learner's own eq. 7
limit ends its episodes sooner once it has succeeded."""
ENV_IDS = {
    "reach_rl_ros/PaperArm-v0": "reach_rl_ros.gym.envs:PaperArmEnv",
    "reach_rl_ros/Armar3Reach-v0": "reach_rl_ros.gym.envs:Armar3ReachEnv",
    "reach_rl_ros/Arena2D-v0": "reach_rl_ros.gym.envs:Arena2DEnv",
    "reach_rl_ros/PaperArmReachGoal-v0": "reach_rl_ros.gym.goal_env:PaperArmReachGoalEnv",
    "reach_rl_ros/Armar3ReachGoal-v0": "reach_rl_ros.gym.goal_env:Armar3ReachGoalEnv",
}
"""The last two are goal-conditioned (a target per episode, Dict observations; gym.goal_env)."""


def register_envs() -> None:
    """Register the ids that are not registered yet (importing twice is harmless)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point,
                               max_episode_steps=MAX_EPISODE_STEPS)


register_envs()

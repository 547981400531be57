"""An env wrapper that logs every finished episode, so that a deep learner's run is scored from
what the env saw, not from the learner's own bookkeeping (gymnasium only, no SB3)."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from bench.peers.metrics import EpisodeLog


class EpisodeRecorder(gymnasium.Wrapper):
    """Appends (length, touched) to ``log`` whenever an episode terminates or is truncated.

    Touched is the env's ``info["is_success"]`` at the episode's last step; an episode cut
    short by a ``reset`` before it ended is not logged (SB3 never does that).
    """

    def __init__(self, env: gymnasium.Env, log: EpisodeLog | None = None) -> None:
        super().__init__(env)
        self.log = EpisodeLog() if log is None else log
        self.episode_steps = 0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.episode_steps = 0
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_steps += 1
        if terminated or truncated:
            self.log.add(self.episode_steps, bool(info.get("is_success", False)))
            self.episode_steps = 0
        return obs, reward, terminated, truncated, info

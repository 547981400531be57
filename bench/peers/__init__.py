"""bench/peers: Stable-Baselines3's SAC, PPO and TD3 side by side with the kernel learner on the
project's Gymnasium envs (``python -m bench.peers.run_peers``). Only ``run_peers`` needs SB3
and torch, and only when it runs; the metrics, the episode recorder and the figure do not."""

"""Training, imitation and benchmarking of learned policies on the cobot7 environments.

- :mod:`agents.train`: ``cobot7 train`` (SAC, TD3, PPO with stable-baselines3; HER for Reach,
  VecNormalize where the config asks; checkpoints and ``--resume``).
- :mod:`agents.imitation`: ``cobot7 bc``, behaviour cloning of the paper's controller
  (:class:`cobot7_env.envs.expert.Expert`) into an SB3 SAC policy, in plain torch.
- :mod:`agents.bench`: ``cobot7 bench``, the expert and every trained agent on the same seeded
  episodes, nominal and mismatched plants.
- :mod:`agents.config`: the rl-zoo3-style hyperparameter files in ``agents/configs/``.
- :mod:`agents.runs`: the run directory (atomic artifacts, metadata, checkpoints, learning curve).

Nothing here is imported by ``cobot7_env``; it needs the ``rl`` extra (stable-baselines3, torch).
"""
ALGOS = ("sac", "td3", "ppo")

"""``cobot7_agents`` (the ``agents/`` folder): training, imitation and benchmarking of learned
policies on the cobot7 environments.

- :mod:`cobot7_agents.train`: ``cobot7 train`` (SAC, TD3, PPO with stable-baselines3; HER for Reach,
  VecNormalize where the config asks; checkpoints (:mod:`cobot7_agents.checkpoints`) and ``--resume``).
- :mod:`cobot7_agents.imitation`: ``cobot7 bc``, behaviour cloning of the paper's controller
  (:class:`cobot7_env.envs.expert.Expert`) into an SB3 SAC policy, in plain torch.
- :mod:`cobot7_agents.bench`: ``cobot7 bench``, the expert and every trained agent on the same seeded
  episodes, nominal and mismatched plants.
- :mod:`cobot7_agents.bench_report`: the bench's tables (markdown, CSV), bench.json and plots.
- :mod:`cobot7_agents.config`: the rl-zoo3-style hyperparameter files in ``agents/configs/``.
- :mod:`cobot7_agents.rundir`: ``cobot7 train``'s options, a new run's resolved config, and the run
  directory it trains into (made and locked, or a resumed run's own config).
- :mod:`cobot7_agents.runs`: the run directory (atomic artifacts, metadata, checkpoints, learning curve).
- :mod:`cobot7_agents.loading`: loading saved models and VecNormalize statistics (model files from
  before the rename, which name ``agents.extractors``, included).
- :mod:`cobot7_agents.extractors`: the goal-error features extractor of the Reach configs.
- :mod:`cobot7_agents.actor`: a trained policy's deterministic actor as a plain numpy description.
- :mod:`cobot7_agents.onnx_export`: ``cobot7 export onnx``, that description as an ONNX graph (the
  ``onnx`` extra), checked with onnxruntime.

Nothing here is imported by ``cobot7_env``; it needs the ``rl`` extra (stable-baselines3, torch).
Bad input raises a :mod:`cobot7_env.errors` class (or an OSError with the path as ``filename``).
"""

#: The algorithms ``cobot7 train`` runs: stable-baselines3's SAC, TD3, PPO and sb3-contrib's TQC, CrossQ.
ALGOS = ("sac", "td3", "ppo", "tqc", "crossq")

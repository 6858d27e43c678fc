# CrossQ on cobot7/Reach-v0 (sb3-contrib's CrossQ: batch-renormalised critics, no target networks,
# the policy updated every 3rd step; rl-zoo3's crossq.yml). Its update concatenates observation
# tensors, so it takes no Dict observation and no HER: it trains on the goal Dict flattened
# (env_wrapper, rl-zoo3's key; cobot7_agents.wrappers), with the goal error of sac_reach.yaml's
# extractor appended by FlatGoalErrorExtractor (the same features on the flat vector). The env
# choices are sac_reach.yaml's. Critics [256, 256]: rl-zoo3's MuJoCo entries use [2048, 2048], 64x
# the multiply-adds per update (on this machine's CPU 4.5x the wall time per step at [1024, 1024]).
cobot7/Reach-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  env_wrapper: gymnasium.wrappers.FlattenObservation
  env_kwargs:
    control: task
    reward_type: dense
    reward_position_weight: 20.0
    reward_termination_weight: 50.0
    max_angular_speed: 0.1
  buffer_size: 100000
  batch_size: 256
  learning_rate: 0.001
  learning_starts: 1000
  gamma: 0.95
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_delay: 3
  policy_kwargs:
    net_arch: {pi: [64, 64], qf: [256, 256]}
    features_extractor_class: FlatGoalErrorExtractor
    features_extractor_kwargs: {goal_size: 3, error_scale: 0.02}
  normalize: false
  checkpoint_freq: 10000

# TQC + HER on cobot7/Reach-v0 (sb3-contrib's TQC; rl-zoo3's tqc.yml PandaReach-style entry): the
# env choices, HER and the GoalErrorExtractor of sac_reach.yaml, with TQC's distributional critics
# (2 critics of 25 quantiles, the top 2 of each dropped: its defaults) in place of SAC's two Q.
cobot7/Reach-v0:
  n_timesteps: 50000
  policy: MultiInputPolicy
  env_kwargs:
    control: task
    reward_type: dense
    reward_position_weight: 20.0
    reward_termination_weight: 50.0
    max_angular_speed: 0.1
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
    copy_info_dict: true  # compute_reward reads the violation (and dense terms) from info
  buffer_size: 100000
  batch_size: 256
  learning_rate: 0.001
  learning_starts: 1000
  gamma: 0.95
  tau: 0.05
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  top_quantiles_to_drop_per_net: 2
  policy_kwargs:
    net_arch: [64, 64]
    n_critics: 2
    n_quantiles: 25
    features_extractor_class: GoalErrorExtractor
    features_extractor_kwargs: {error_scale: 0.02}
  normalize: false
  checkpoint_freq: 10000

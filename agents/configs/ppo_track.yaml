# PPO on the cobot7 tracking tasks (rl-zoo3 style): VecNormalize on observations and rewards.
cobot7/TrackLine-v0: &track
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 4
  env_kwargs:
    control: residual
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -2.0
  checkpoint_freq: 20000
  control_overrides:
    residual:
      env_kwargs:
        residual_fraction: 0.25
        reward_position_weight: 100.0
cobot7/TrackCircle-v0: *track
cobot7/TrackRandom-v0: *track

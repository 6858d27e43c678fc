# TD3 on the cobot7 tracking tasks (rl-zoo3 style; see sac_track.yaml for the residual choices).
cobot7/TrackLine-v0: &track
  n_timesteps: 100000
  policy: MlpPolicy
  env_kwargs:
    control: residual
  buffer_size: 300000
  batch_size: 256
  learning_rate: 0.001
  learning_starts: 2000
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs:
    net_arch: [256, 256]
  normalize:
    norm_obs: true
    norm_reward: false
  checkpoint_freq: 10000
  control_overrides:
    residual:
      env_kwargs:
        residual_fraction: 0.25
        reward_position_weight: 100.0
cobot7/TrackCircle-v0: *track
cobot7/TrackRandom-v0: *track

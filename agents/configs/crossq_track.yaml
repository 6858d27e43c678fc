# CrossQ on the cobot7 tracking tasks (sb3-contrib; one entry shared by the three Track IDs): the
# hyperparameters of sac_track.yaml (the residual mode, 25 % of tau_max, VecNormalize on the
# observations: its reasoning is there), with CrossQ's batch-renormalised critics, which have no
# target networks (so no tau), and its policy update every 3rd step. Not trained in the shipped
# benchmark (agents/grids/transfer.yaml trains CrossQ on Reach): a starting point, not a result.
cobot7/TrackLine-v0: &track
  n_timesteps: 100000
  policy: MlpPolicy
  env_kwargs:
    control: residual
  buffer_size: 300000
  batch_size: 256
  learning_rate: 0.0003
  learning_starts: 2000
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.1
  policy_delay: 3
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
    torque:
      n_timesteps: 1000000
cobot7/TrackCircle-v0: *track
cobot7/TrackRandom-v0: *track

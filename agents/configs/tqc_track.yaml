# TQC on the cobot7 tracking tasks (sb3-contrib; one entry shared by the three Track IDs): the
# hyperparameters of sac_track.yaml, with TQC's distributional critics (2 x 25 quantiles, the top 2
# of each dropped: its defaults) in place of SAC's two Q. What follows is sac_track.yaml's reasoning.
# The residual mode is the one SAC is meant for here: the nominal computed torque already tracks,
# and the policy learns what the nominal model gets wrong (unknown payload, friction); the
# residual is allowed 25% of tau_max (an unknown 2 kg at ~0.6 m needs ~12 N m on joint 2, 10% of
# its limit). VecNormalize on the observations only: the position errors the policy must react to
# are millimetres, next to normalised joint positions of order 1.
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
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.1
  top_quantiles_to_drop_per_net: 2
  policy_kwargs:
    net_arch: [256, 256]
    n_quantiles: 25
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

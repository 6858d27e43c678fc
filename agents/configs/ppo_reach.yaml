# PPO on cobot7/Reach-v0 (rl-zoo3 style). No HER (on-policy), so the dense reward; VecNormalize on
# observations and rewards, which PPO needs with these unscaled terms.
cobot7/Reach-v0:
  n_timesteps: 200000
  policy: MultiInputPolicy
  n_envs: 4
  env_kwargs:
    control: task
    reward_type: dense
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
  checkpoint_freq: 20000

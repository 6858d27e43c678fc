# Behaviour cloning of the expert on cobot7/Reach-v0 in task mode (see bc_track.yaml).
cobot7/Reach-v0:
  env_kwargs:
    control: task
  episodes: 100
  noise_std: 0.1
  epochs: 200
  batch_size: 256
  learning_rate: 0.001
  policy_kwargs:
    net_arch: [256, 256]

# Behaviour cloning of the expert (cobot7_env.Expert) on the tracking tasks: see agents/imitation.py.
# The task mode is the one worth cloning (residual mode's expert action is zero; torque mode needs
# the reference joint trajectory, which the observation does not carry). DART-style noise: the
# executed action is the expert's plus Gaussian noise (std rising from 0 to noise_std over the
# episodes), the label is always the clean expert action, so the data covers the states the
# clone's own errors lead to.
cobot7/TrackLine-v0: &track
  env_kwargs:
    control: task
  episodes: 60
  noise_std: 0.1
  epochs: 300
  batch_size: 256
  learning_rate: 0.001
  policy_kwargs:
    net_arch: [256, 256]
cobot7/TrackCircle-v0: *track
cobot7/TrackRandom-v0: *track

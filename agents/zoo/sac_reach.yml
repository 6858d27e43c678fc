# GENERATED from agents/configs/sac_reach.yaml by cobot7_agents.config.write_zoo_files
# (python -m cobot7_agents.config): edit that file and regenerate; do not edit this one.
# rl-zoo3's own format (-conf), e.g.
#   python -m rl_zoo3.train --algo sac --env cobot7/Reach-v0 --gym-packages cobot7_env -conf agents/zoo/sac_reach.yml
#   python -m rl_zoo3.enjoy --algo sac --env cobot7/Reach-v0 --gym-packages cobot7_env -f logs --no-render
# Checkpoints: the zoo's --save-freq (the project's checkpoint_freq is not a zoo key).
cobot7/Reach-v0:
  n_timesteps: 50000
  policy: MultiInputPolicy
  env_kwargs: {control: task, reward_type: dense, reward_position_weight: 20.0, reward_termination_weight: 50.0, max_angular_speed: 0.1}
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: {n_sampled_goal: 4, goal_selection_strategy: future, copy_info_dict: true}
  buffer_size: 100000
  batch_size: 256
  learning_rate: 0.001
  learning_starts: 1000
  gamma: 0.95
  tau: 0.05
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  normalize: false
  n_envs: 1
  policy_kwargs: dict(net_arch=[64, 64], n_critics=2, features_extractor_class=__import__('cobot7_agents.extractors', fromlist=['GoalErrorExtractor']).GoalErrorExtractor, features_extractor_kwargs=dict(error_scale=0.02))
  monitor_kwargs: dict(info_keywords=('is_success',))

# SAC + HER on cobot7/Reach-v0 from the scene camera's pictures (issue 28 item 2's pixel result,
# docs/AGENTS.md "Training on pixels"): sac_reach.yaml's env choices and HER, the observation
# obs_mode "rgb" at 84x84 (the picture, the goal and the hand's position: no joint state), each
# picture through SB3's NatureCNN (PixelGoalExtractor, agents/extractors.py).
# - share_features_extractor: one CNN for the actor and the critics, trained by the critics' loss
#   (SB3's SAC default gives each its own: three CNNs' backward passes per gradient step on a CPU);
# - batch_size 64 and a 20k-transition buffer: a picture is 21 kB, twice per transition (obs and
#   next_obs), so 20k transitions hold ~0.9 GB;
# - `--hyperparams policy_kwargs.features_extractor_kwargs.see_achieved_goal=false` hides the hand's
#   position from the network: it must then read it from the picture.
cobot7/Reach-v0:
  n_timesteps: 20000
  policy: MultiInputPolicy
  env_kwargs:
    control: task
    reward_type: dense
    reward_position_weight: 20.0
    reward_termination_weight: 50.0
    max_angular_speed: 0.1
    obs_mode: rgb
    cameras: [scene]
    image_size: 84
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
    copy_info_dict: true
  buffer_size: 20000
  batch_size: 64
  learning_rate: 0.001
  learning_starts: 1000
  gamma: 0.95
  tau: 0.05
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [64, 64]
    n_critics: 2
    share_features_extractor: true
    features_extractor_class: PixelGoalExtractor
    features_extractor_kwargs: {error_scale: 0.02}
  normalize: false
  checkpoint_freq: 1000

# SAC + HER on cobot7/Reach-v0 from the scene camera's pictures (issue 28 item 2's pixel result,
# docs/AGENTS.md "Training on pixels", agents/grids/pixels.yaml): sac_reach.yaml's env choices and HER, the observation
# obs_mode "rgb" at 84x84 (the picture, the goal and the hand's position: no joint state), each
# picture through SB3's NatureCNN (PixelGoalExtractor, agents/extractors.py).
# - share_features_extractor: one CNN for the actor and the critics (SB3's SAC default gives each its
#   own: two CNNs' backward passes and the target critic's forward pass per gradient step). SB3
#   trains a shared CNN through the actor's loss only (the critics' optimiser leaves it out and
#   their features carry no gradient): enough here, where the goal error carries the task; the
#   grid's row that hides the hand's position gives each network its own CNN;
# - batch_size 64 and a 20k-transition buffer: a picture is 21 kB, twice per transition (obs and
#   next_obs), so 20k transitions hold ~0.9 GB;
# - the picture shows the episode's goal, not HER's relabelled ones: the goal error vector carries
#   the goal the reward pays for (agents/grids/pixels.yaml's second row: no HER, the hand hidden).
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

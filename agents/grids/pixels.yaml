# Issue 28 item 2's pixel result (docs/AGENTS.md "Training on pixels"): SAC on Reach-v0 in task mode
# from the scene camera's 84x84 pictures (agents/configs/pixels/sac_reach_rgb.yaml), one seed, a
# checkpoint (and its 20-episode evaluation) every 1k steps, two rows:
# - HER and the goal error: the network sees the picture, the goal and the hand's position, 10k
#   steps (the picture shows the episode's goal, HER's relabelled goals are not in it: the error
#   vector carries the goal);
# - the hand's position hidden (see_achieved_goal false): the picture must say where the hand is,
#   without HER (the goal the reward pays for is then the one in the picture), each network with a
#   CNN of its own (SB3's SAC trains a shared CNN through the actor's loss only), 20k steps.
# Run:    cobot7 sweep agents/grids/pixels.yaml --out runs/sweep_pixels --workers 1
# Report: cobot7 bench --sweep runs/sweep_pixels --out docs/results/sweep_pixels
seed: 0
env: cobot7/Reach-v0
algo: sac
control: task
config: ../configs/pixels/sac_reach_rgb.yaml
steps: [10000, 20000]
hyperparams:
  - {}
  - {policy_kwargs: {share_features_extractor: false, features_extractor_kwargs: {see_achieved_goal: false}},
     replay_buffer_class: null, replay_buffer_kwargs: null}
exclude:
  - {steps: 10000, hyperparams: {policy_kwargs: {share_features_extractor: false, features_extractor_kwargs: {see_achieved_goal: false}},
                                 replay_buffer_class: null, replay_buffer_kwargs: null}}
  - {steps: 20000, hyperparams: {}}
checkpoint_freq: 1000
eval: {episodes: 20, seed: 1000}

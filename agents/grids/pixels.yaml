# Issue 28 item 2's pixel result (docs/AGENTS.md "Training on pixels"): SAC + HER on Reach-v0 in
# task mode from the scene camera's 84x84 pictures (agents/configs/pixels/sac_reach_rgb.yaml), one
# seed, a checkpoint (and its 20-episode evaluation) every 1k steps:
# - the network sees the picture, the goal and the hand's position (the goal error), 10k steps;
# - the hand's position hidden (see_achieved_goal false): the picture must say where the hand is,
#   30k steps.
# Run:    cobot7 sweep agents/grids/pixels.yaml --out runs/sweep_pixels --workers 1
# Report: cobot7 bench --sweep runs/sweep_pixels --out docs/results/sweep_pixels
seed: 0
env: cobot7/Reach-v0
algo: sac
control: task
config: ../configs/pixels/sac_reach_rgb.yaml
steps: [10000, 30000]
hyperparams:
  - {}
  - {policy_kwargs: {features_extractor_kwargs: {see_achieved_goal: false}}}
exclude:
  - {steps: 10000, hyperparams: {policy_kwargs: {features_extractor_kwargs: {see_achieved_goal: false}}}}
  - {steps: 30000, hyperparams: {}}
checkpoint_freq: 1000
eval: {episodes: 20, seed: 1000}

# The grid behind the README's agents table (issue 17): 15 cells, 5 training seeds each of
#   SAC+HER and TD3+HER on Reach-v0 in task mode, 20k steps (the nominal plant), and
#   residual SAC on TrackLine-v0 under the mismatch (2 kg payload, friction 1 N m s/rad), 50k steps.
# Run:    cobot7 sweep agents/grids/readme.yaml --out runs/sweep_readme --workers 2
# Report: cobot7 bench --sweep runs/sweep_readme --out docs/results/sweep_readme
# A grid is one product of its axes; the two experiments differ in five keys, so the
# combinations that mix them are excluded below (2 x 2 x 2 x 2 x 2 x 5 = 160, less the 145 mixed).
# TrackLine first: its cells are the longest, so two workers finish together.
env: [cobot7/TrackLine-v0, cobot7/Reach-v0]
algo: [sac, td3]
control: [task, residual]
mismatch: [false, true]
steps: [20000, 50000]
seed: [0, 1, 2, 3, 4]
# A checkpoint (and its evaluation: a point of the sample-efficiency curves) every 5k steps.
checkpoint_freq: 5000
exclude:
  - {env: cobot7/Reach-v0, control: residual}
  - {env: cobot7/Reach-v0, mismatch: true}
  - {env: cobot7/Reach-v0, steps: 50000}
  - {env: cobot7/TrackLine-v0, algo: td3}
  - {env: cobot7/TrackLine-v0, control: task}
  - {env: cobot7/TrackLine-v0, mismatch: false}
  - {env: cobot7/TrackLine-v0, steps: 20000}
# The README's episodes: 20 per cell (and per checkpoint), reset seeds 1000..1019.
eval: {episodes: 20, seed: 1000}

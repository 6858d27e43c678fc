# The grid behind issue 25's benchmark (the README's agents table, docs/AGENTS.md): 50 cells, 5
# training seeds a row, every cell's final model evaluated on every engine, nominal and mismatched:
# - Reach-v0 in task mode, the nominal plant, 10k steps: SAC, TD3 and TQC (HER, the goal-error
#   extractor) and CrossQ (no HER: its update takes no Dict observation, so it trains on the goal
#   Dict flattened, the goal error appended); a checkpoint every 1k steps gives the steps to 95 % success;
# - Reach-v0 in torque mode from scratch (joint_limits enforce, no expert inside the action), TD3,
#   30k steps: what the paper's structure (task mode's CLIK and computed torque) buys;
# - TrackLine-v0, residual SAC under the mismatch with the plant randomised per reset
#   (cobot7_agents.config.RANDOMIZE), 50k steps, trained on PyBullet only or on all four engines;
#   and across engines with no residual on joint 7 (residual_fraction 0 there: the ablation of
#   docs/AGENTS.md, benchmarks/ablate_transfer.py, found the policies' joint-7 residual undamps that
#   joint on the nominal plant, Kd M_77 = 0.02 N m s/rad);
# - both TrackLine engine rows again with one in four episodes on the nominal plant (the env's
#   randomize key nominal_probability 0.25 over the preset's ranges: agents/grids/transfer_nominal.yaml's
#   experiment, docs/AGENTS.md), the recipe that holds the nominal plant too.
# Run:    cobot7 sweep agents/grids/transfer.yaml --out runs/sweep_transfer --workers 2
# Report: cobot7 bench --sweep runs/sweep_transfer --out docs/results/sweep_transfer
# A grid is one product of its axes; the rows differ in several keys, so the combinations that mix
# them are excluded below. Seed by seed, every row's cell of a seed before the next seed's (the
# sweep runs in parts over sessions, so every row has about as many seeds whenever it stops),
# TrackLine first in a seed; the order is not in a cell's hash, so reordering keeps every cell done.
seed: [0, 1, 2, 3, 4]
env: [cobot7/TrackLine-v0, cobot7/Reach-v0]
algo: [sac, td3, tqc, crossq]
control: [task, torque, residual]
mismatch: [false, true]
randomize: [false, true]
steps: [10000, 30000, 50000]
env_kwargs: [{}, {joint_limits: enforce}, {residual_fraction: [0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.0]},
             {randomize: {nominal_probability: 0.25}}]
engines: [[pybullet, mujoco, ideal, fmu], [pybullet]]
# A checkpoint (and its evaluation: a point of the curves) every 1k steps on Reach, 5k on TrackLine.
checkpoint_freq: [1000, 5000]
exclude:
  - {env: cobot7/Reach-v0, control: residual}
  - {env: cobot7/Reach-v0, mismatch: true}
  - {env: cobot7/Reach-v0, randomize: true}
  - {env: cobot7/Reach-v0, engines: [pybullet, mujoco, ideal, fmu]}
  - {env: cobot7/Reach-v0, steps: 50000}
  - {env: cobot7/Reach-v0, checkpoint_freq: 5000}
  - {env: cobot7/Reach-v0, control: task, steps: 30000}
  - {env: cobot7/Reach-v0, control: task, env_kwargs: {joint_limits: enforce}}
  - {env: cobot7/Reach-v0, control: torque, algo: [sac, tqc, crossq]}
  - {env: cobot7/Reach-v0, control: torque, steps: 10000}
  - {env: cobot7/Reach-v0, control: torque, env_kwargs: {}}
  - {env: cobot7/Reach-v0, env_kwargs: {residual_fraction: [0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.0]}}
  - {env: cobot7/Reach-v0, env_kwargs: {randomize: {nominal_probability: 0.25}}}
  - {env: cobot7/TrackLine-v0, engines: [pybullet], env_kwargs: {residual_fraction: [0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.0]}}
  - {env: cobot7/TrackLine-v0, control: [task, torque]}
  - {env: cobot7/TrackLine-v0, algo: [td3, tqc, crossq]}
  - {env: cobot7/TrackLine-v0, mismatch: false}
  - {env: cobot7/TrackLine-v0, randomize: false}
  - {env: cobot7/TrackLine-v0, steps: [10000, 30000]}
  - {env: cobot7/TrackLine-v0, env_kwargs: {joint_limits: enforce}}
  - {env: cobot7/TrackLine-v0, checkpoint_freq: 1000}
# 20 episodes per cell and checkpoint (reset seeds 1000..1019), on the cell's own plant; the final
# model also on each engine, nominal and mismatched.
eval: {episodes: 20, seed: 1000, engines: [pybullet, mujoco, ideal, fmu], plants: [nominal, mismatch]}

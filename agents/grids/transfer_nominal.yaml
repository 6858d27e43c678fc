# Issue 25's nominal-plant target, one experiment before it is shipped (docs/AGENTS.md "Across
# engines"): transfer.yaml's across-engines TrackLine row (residual SAC, the randomised mismatch,
# 50k steps, all four engines, the same evaluation), with one in four episodes on the nominal plant
# (the env's randomize key nominal_probability 0.25 over cobot7_agents.config.RANDOMIZE's ranges).
# Its seed 0 beside transfer.yaml's seed 0 of that row: the same seed, not the same episodes (the
# key's draw moves every later draw of the env's generator).
# Run:    cobot7 sweep agents/grids/transfer_nominal.yaml --out runs/sweep_nominal --workers 1
seed: [0]
env: cobot7/TrackLine-v0
algo: sac
control: residual
mismatch: true
randomize: true
steps: 50000
checkpoint_freq: 5000
engines: [[pybullet, mujoco, ideal, fmu]]
env_kwargs:
  randomize: {nominal_probability: 0.25}
eval: {episodes: 20, seed: 1000, engines: [pybullet, mujoco, ideal, fmu], plants: [nominal, mismatch]}

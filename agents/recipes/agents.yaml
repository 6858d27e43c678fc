# Trained agents' episodes as Minari datasets: cobot7 dataset create --recipe agents/recipes/agents.yaml
# (docs/datasets.md; sizes and creation times in BENCHMARKS.md). The agents are cells of the shipped
# transfer sweep (agents/grids/transfer.yaml; its results: docs/results/sweep_transfer), whose
# model files are not committed: train them first, from the checkout's root, with
#   cobot7 sweep agents/grids/transfer.yaml --out runs/sweep_transfer --workers 2
# (a cell's directory name is its hash, the same on every machine). Each dataset's metadata names
# the run's algorithm; its ref_max_score is the expert's.
# - TD3+HER on Reach-v0 in task mode, seed 0 (95 % success from its 2k checkpoint);
# - residual SAC on TrackLine-v0 trained across the four engines with one in four episodes on the
#   nominal plant, seed 0, on the nominal and on the mismatched plant.
episodes: 10
seed: 0
ref_episodes: 3
datasets:
  - {env: cobot7/Reach-v0, control: task, policy: runs/sweep_transfer/cells/td3_reach_task_pybullet_s0-872d32ea7443}
  - env: cobot7/TrackLine-v0
    control: residual
    policy: runs/sweep_transfer/cells/sac_trackline_residual_mismatch_rand_pybullet-mujoco-ideal-fmu_s0-cd1b1366ba29
  - env: cobot7/TrackLine-v0
    control: residual
    policy: runs/sweep_transfer/cells/sac_trackline_residual_mismatch_rand_pybullet-mujoco-ideal-fmu_s0-cd1b1366ba29
    mismatch: true

# The standard set of cobot7 Minari datasets: cobot7 dataset create --recipe agents/recipes/standard.yaml
# (docs/datasets.md; sizes and creation times in BENCHMARKS.md). The expert is defined in every
# control mode of every ID, so each gets its dataset, on the nominal plant and on the mismatched one
# (cobot7_agents.config.MISMATCH: +2 kg payload, joint friction 1 N m s/rad). IDs are the defaults,
# cobot7/<task>-<control>-expert[-mismatch]-v0.
#
# A trained agent's episodes (policy: RUN, a run directory): agents/recipes/agents.yaml, the
# transfer sweep's agents (the shipped sweeps commit results, not models: train them first); add
# an entry per run directory you have, e.g.
#   - {env: cobot7/Reach-v0, policy: runs/sac_reach_task_s0}
episodes: 10
seed: 0
ref_episodes: 3
datasets:
  - env: [cobot7/TrackCircle-v0, cobot7/TrackLine-v0, cobot7/TrackRandom-v0, cobot7/Reach-v0]
    control: [torque, residual, task]
  - env: [cobot7/TrackCircle-v0, cobot7/TrackLine-v0, cobot7/TrackRandom-v0, cobot7/Reach-v0]
    control: [torque, residual, task]
    mismatch: true

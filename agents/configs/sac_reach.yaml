# SAC + HER on cobot7/Reach-v0 (rl-zoo3 style; after rl-zoo3's PandaReach entry in hyperparams/sac.yml:
# HER future/4, gamma 0.95, lr 1e-3, tau 0.05, [64, 64]). Task mode: the action is an end-effector
# velocity. What the real runs (docs/AGENTS.md) led to, against rl-zoo3's PandaReach recipe:
# - GoalErrorExtractor (agents/extractors.py): the policy and critics also get (goal - p) / 2 cm.
#   Without it the 1 cm radius is a small difference of two ~0.3 m inputs, and the deterministic
#   policy stopped 1.4-2.6 cm short (0-5 % success at 50k, 5 % at 100k); with it, 100 % at 20k steps
#   (3 seeds). VecNormalize on the observations (rl-zoo3's normalize) also works, a little slower
#   (90-95 % at 20k, 100 % at 30k) and coarser early (final error 4-6 mm at 20-30k, against 1.6-2.0).
# - the sparse reward at the env's 1 cm radius gave 0% success at 20k steps twice (with the full
#   1 rad/s orientation rate the saturated policy drove the arm into joint limits); the dense reward
#   with HER learns to come within 2-3 cm;
# - panda-gym's Reach action has no orientation; here max_angular_speed 0.1 rad/s keeps the unused
#   orientation dims from tipping the tool over (an interface kwarg: the benchmark keeps it);
# - reward_position_weight 20 (training only: the benchmark scores with the default reward): at the
#   default 1 a 3 cm error is worth 0.03 per step, below SAC's entropy bonus, and the policy stopped
#   ~3.5 cm short; the termination penalty 50 keeps it from dominating the critic's scale;
# - n_critics 2 (clipped double Q; rl-zoo3 uses 1 for PandaReach).
cobot7/Reach-v0:
  n_timesteps: 50000
  policy: MultiInputPolicy
  env_kwargs:
    control: task
    reward_type: dense
    reward_position_weight: 20.0
    reward_termination_weight: 50.0
    max_angular_speed: 0.1
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs:
    n_sampled_goal: 4
    goal_selection_strategy: future
    copy_info_dict: true  # compute_reward reads the violation (and dense terms) from info
  buffer_size: 100000
  batch_size: 256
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
    features_extractor_class: GoalErrorExtractor
    features_extractor_kwargs: {error_scale: 0.02}
  normalize: false
  checkpoint_freq: 10000

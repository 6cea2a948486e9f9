# TRPO on the sparse reward, no guidance (the paper's TRPO baseline).
name: idp_trpo
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: trpo
guidance:
  type: none
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

# TRPO on the sparse reward, no guidance (the paper's TRPO baseline).
name: idp_trpo
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: trpo
guidance:
  type: none
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

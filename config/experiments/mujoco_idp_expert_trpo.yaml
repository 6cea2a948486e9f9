# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
name: idp_expert_trpo
env:
  id: InvertedDoublePendulum-v5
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
  snapshot_every: 1

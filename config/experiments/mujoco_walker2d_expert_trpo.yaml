# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
name: walker2d_expert_trpo
env:
  id: Walker2d-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: trpo
guidance:
  type: none
train:
  iterations: 1500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5
  snapshot_every: 25

# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
name: idp_expert_trpo
env:
  id: InvertedDoublePendulum-v5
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
  snapshot_every: 1

# BC: behavior cloning only (evaluated every iteration, no RL updates).
name: idp_bc
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: bc
guidance:
  type: demonstrations
  path: ../../benchmarks/results/idp_behavior_demos.npz
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

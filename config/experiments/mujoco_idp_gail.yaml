# GAIL: TRPO generator on the reward -log(1 - B(s, a)); environment reward unused.
name: idp_gail
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: gail
guidance:
  type: demonstrations
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  path: ../../benchmarks/results/idp_behavior_demos.npz
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

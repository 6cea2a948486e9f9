# GAIL: TRPO generator on the reward -log(1 - B(s, a)); environment reward unused.
name: idp_gail
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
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

# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 7 observation entries.
name: idp_pofd_censored
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: pofd
guidance:
  type: demonstrations
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  path: ../../benchmarks/results/idp_behavior_demos.npz
  projection: [0, 1, 2, 3, 4, 5, 6]
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

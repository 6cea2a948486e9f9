# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 10 observation entries.
name: walker2d_pofd_censored
env:
  id: SparseWalker2d-v5
  eval_id: Walker2d-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: pofd
guidance:
  type: demonstrations
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  path: ../../data/mujoco_demos/Walker2d.npz
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
train:
  iterations: 1500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 14 observation entries.
name: halfcheetah_pofd_censored
env:
  id: SparseHalfCheetah-v5
  eval_id: HalfCheetah-v5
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
  path: ../../data/mujoco_demos/HalfCheetah.npz
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]
train:
  iterations: 2500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

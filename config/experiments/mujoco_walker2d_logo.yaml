# LOGO, sparse Walker2d-v5, demonstrations from the official LOGO arrays (the product makes its own with `logo demos`).
# Paper, table "Hyperparameters": delta_0 0.03 (complete) / 0.05 (incomplete), alpha 0.95, K_delta 50, batch 20000.
name: walker2d_logo
env:
  id: SparseWalker2d-v5
  eval_id: Walker2d-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: logo
guidance:
  type: demonstrations
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  path: ../../data/mujoco_demos/Walker2d.npz
  delta_0: 0.03
  alpha: 0.95
  k_delta: 50
train:
  iterations: 1500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

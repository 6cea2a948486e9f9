# LOGO with censored demonstrations: the discriminator sees o(s) = the first 7 observation
# entries (paper, section 6.1 setting 2). Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
name: idp_logo_censored
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: logo
guidance:
  type: demonstrations
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  path: ../../benchmarks/results/idp_behavior_demos.npz
  projection: [0, 1, 2, 3, 4, 5, 6]
  delta_0: 0.1
  alpha: 0.9
  k_delta: 5
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

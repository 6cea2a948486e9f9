# LOGO guided by the official LOGO demonstrations (first 9 columns = the -v5 observation).
# Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
name: idp_logo_official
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
  path: ../../data/mujoco_demos/InvertedDoublePendulum.npz
  demo_obs_columns: 9
  # Column 8 of -v5 (a constraint force) is 0 throughout the -v2 arrays, nonzero in -v5:
  # the discriminator would separate on it alone, so o(s) drops it.
  projection: [0, 1, 2, 3, 4, 5, 6, 7]
  delta_0: 0.2
  alpha: 0.9
  k_delta: 5
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

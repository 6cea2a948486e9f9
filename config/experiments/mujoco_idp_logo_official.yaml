# LOGO guided by the official LOGO demonstrations (first 9 columns = the -v5 observation).
# Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
name: idp_logo_official
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  name: logo
guidance:
  type: demonstrations
  path: /work/shared/data/logo_official_demos/InvertedDoublePendulum.npz
  demo_obs_columns: 9
  delta_0: 0.2
  alpha: 0.9
  k_delta: 5
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

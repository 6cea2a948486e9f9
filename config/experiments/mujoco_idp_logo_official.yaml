# LOGO guided by the official LOGO demonstrations (first 9 columns = the -v5 observation).
# Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
base: mujoco_idp_logo.yaml
name: idp_logo_official
guidance:
  path: ../../data/mujoco_demos/InvertedDoublePendulum.npz
  demo_obs_columns: 9
  # Column 8 of -v5 (a constraint force) is 0 throughout the -v2 arrays, nonzero in -v5:
  # the discriminator would separate on it alone, so o(s) drops it.
  projection: [0, 1, 2, 3, 4, 5, 6, 7]

# LOGO with censored demonstrations: the discriminator sees o(s) = the first 7 observation
# entries (paper, section 6.1 setting 2). Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
base: mujoco_idp_logo.yaml
name: idp_logo_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6]
  delta_0: 0.1

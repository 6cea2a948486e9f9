# LOGO with censored demonstrations: the discriminator sees o(s) = the first 14 observation
# entries (paper, section 6.1 setting 2). Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.95, K_delta 50, batch 20000.
base: mujoco_halfcheetah_logo.yaml
name: halfcheetah_logo_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]
  delta_0: 0.1

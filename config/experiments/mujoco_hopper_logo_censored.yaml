# LOGO with censored demonstrations: the discriminator sees o(s) = the first 7 observation
# entries (paper, section 6.1 setting 2). Paper, table "Hyperparameters": delta_0 0.01 (complete) / 0.02 (incomplete), alpha 0.95, K_delta 50, batch 20000.
base: mujoco_hopper_logo.yaml
name: hopper_logo_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6]
  delta_0: 0.02

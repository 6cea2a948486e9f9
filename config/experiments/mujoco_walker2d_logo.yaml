# LOGO, sparse Walker2d-v5, demonstrations from the official LOGO arrays (the product makes its own with `logo demos`).
# Paper, table "Hyperparameters": delta_0 0.03 (complete) / 0.05 (incomplete), alpha 0.95, K_delta 50, batch 20000.
base: base/mujoco_walker2d.yaml
name: walker2d_logo
algorithm:
  name: logo
guidance:
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  delta_0: 0.03
  alpha: 0.95
  k_delta: 50

# LOGO, sparse Hopper-v5, demonstrations from the official LOGO arrays (the product makes its own with `logo demos`).
# Paper, table "Hyperparameters": delta_0 0.01 (complete) / 0.02 (incomplete), alpha 0.95, K_delta 50, batch 20000.
base: base/mujoco_hopper.yaml
name: hopper_logo
algorithm:
  name: logo
guidance:
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  delta_0: 0.01
  alpha: 0.95
  k_delta: 50

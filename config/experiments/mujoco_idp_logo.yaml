# LOGO, sparse InvertedDoublePendulum-v5, demonstrations from our behavior policy (benchmarks/results/idp_behavior_demos.npz).
# Paper, table "Hyperparameters": delta_0 0.2 (complete) / 0.1 (incomplete), alpha 0.9, K_delta 5, batch 5000.
base: base/mujoco_idp.yaml
name: idp_logo
algorithm:
  name: logo
guidance:
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false
  delta_0: 0.2
  alpha: 0.9
  k_delta: 5

# Sparse InvertedDoublePendulum: the env, the demonstrations (our behavior policy) and the training
# budget of every mujoco_idp_*.yaml (each names its method and what it changes).
base: mujoco.yaml
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
guidance:
  type: demonstrations
  path: ../../../benchmarks/results/idp_behavior_demos.npz
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1

# Sparse Walker2d: the env, the demonstrations (the official LOGO arrays) and the training
# budget of every mujoco_walker2d_*.yaml (each names its method and what it changes).
base: mujoco.yaml
env:
  id: SparseWalker2d-v5
  eval_id: Walker2d-v5
  num_envs: 8
guidance:
  type: demonstrations
  path: ../../../data/mujoco_demos/Walker2d.npz
train:
  iterations: 1500
  batch_size: 20000
  eval_every: 5

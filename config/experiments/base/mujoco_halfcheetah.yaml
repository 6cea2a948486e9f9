# Sparse HalfCheetah: the env, the demonstrations (the official LOGO arrays) and the training
# budget of every mujoco_halfcheetah_*.yaml (each names its method and what it changes).
base: mujoco.yaml
env:
  id: SparseHalfCheetah-v5
  eval_id: HalfCheetah-v5
  num_envs: 8
guidance:
  type: demonstrations
  path: ../../../data/mujoco_demos/HalfCheetah.npz
train:
  iterations: 2500
  batch_size: 20000
  eval_every: 5

# Sparse Hopper: the env, the demonstrations (the official LOGO arrays) and the training
# budget of every mujoco_hopper_*.yaml (each names its method and what it changes).
base: mujoco.yaml
env:
  id: SparseHopper-v5
  eval_id: Hopper-v5
  num_envs: 8
guidance:
  type: demonstrations
  path: ../../../data/mujoco_demos/Hopper.npz
train:
  iterations: 1500  # the authors' code (max_iter_num 1500; the paper gives no count)
  batch_size: 20000
  eval_every: 5

# BC-TRPO: behavior cloning warm start, then TRPO on the sparse reward.
name: halfcheetah_bc_trpo
env:
  id: SparseHalfCheetah-v5
  eval_id: HalfCheetah-v5
  num_envs: 8
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: bc_trpo
guidance:
  type: demonstrations
  path: ../../data/mujoco_demos/HalfCheetah.npz
train:
  iterations: 2500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

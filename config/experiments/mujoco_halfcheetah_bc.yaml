# BC: behavior cloning only (evaluated every iteration, no RL updates).
name: halfcheetah_bc
env:
  id: SparseHalfCheetah-v5
  eval_id: HalfCheetah-v5
  num_envs: 8
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: bc
guidance:
  type: demonstrations
  path: ../../data/mujoco_demos/HalfCheetah.npz
train:
  iterations: 2500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

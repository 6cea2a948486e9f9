# BC: behavior cloning only (evaluated every iteration, no RL updates).
name: hopper_bc
env:
  id: SparseHopper-v5
  eval_id: Hopper-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: bc
guidance:
  type: demonstrations
  path: ../../data/mujoco_demos/Hopper.npz
train:
  iterations: 1500  # the authors' code (max_iter_num 1500; the paper gives no count)
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

# DAPG (Rajeswaran et al. 2018) as its released code runs it (mjrl algos/dapg.py, hand_dapg
# examples/dapg.txt): behavior cloning warm start (the std set to the demonstrations' action
# spread, the mean fitted by squared error, 5 epochs of minibatches of 32), then the
# normalised natural policy gradient without line search (mjrl's step size 0.05: a KL of
# 0.025; damping 1e-4), augmented with the demonstrations at weight lambda_0 lambda_1^k
# (0.01, 0.95). Network, gamma, GAE lambda, value fit and batch are the paper's table, as
# for every method. Full state only.
name: hopper_dapg
env:
  id: SparseHopper-v5
  eval_id: Hopper-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: dapg
  max_kl: 0.025
  damping: 1.0e-4
  dapg_lambda_0: 0.01
  dapg_lambda_1: 0.95
  bc_std: demonstrations
  bc_epochs: 5
  bc_batch_size: 32
guidance:
  type: demonstrations
  path: ../../data/mujoco_demos/Hopper.npz
train:
  iterations: 1500  # the authors' code (max_iter_num 1500; the paper gives no count)
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

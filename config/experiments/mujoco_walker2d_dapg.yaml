# DAPG (Rajeswaran et al. 2018) as its released code runs it (mjrl algos/dapg.py, hand_dapg
# examples/dapg.txt): behavior cloning warm start (the std set to the demonstrations' action
# spread, the mean fitted by squared error, 5 epochs of minibatches of 32), then the
# normalised natural policy gradient without line search (mjrl's step size 0.05: a KL of
# 0.025; damping 1e-4), augmented with the demonstrations at weight lambda_0 lambda_1^k
# (0.01, 0.95). Network, gamma, GAE lambda, value fit and batch are the paper's table, as
# for every method. Full state only.
base: base/mujoco_walker2d.yaml
name: walker2d_dapg
algorithm:
  name: dapg
  max_kl: 0.025
  damping: 1.0e-4
  dapg_lambda_0: 0.01
  dapg_lambda_1: 0.95
  bc_std: demonstrations
  bc_epochs: 5
  bc_batch_size: 32

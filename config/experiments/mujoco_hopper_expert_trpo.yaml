# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
name: hopper_expert_trpo
env:
  id: Hopper-v5
  num_envs: 8
algorithm:
  dtype: float64  # as the authors' code (and the benchmark runs)
  name: trpo
guidance:
  type: none
train:
  iterations: 1500  # the authors' code (max_iter_num 1500; the paper gives no count)
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5
  snapshot_every: 25

name: obstacle_logo_demos
env:
  id: logo_agent/BulletObstacle-v0
  kwargs:
    reward: sparse
  eval_id: null
  eval_kwargs: {}
  num_envs: 4
  workers: 0
  collect_in_workers: false
  task: obstacle
algorithm:
  name: logo
  normalize_obs: false
  obs_clip: null
  gamma: 0.99
  gae_lambda: 0.95
  max_kl: 0.01
  damping: 0.01
  cg_iters: 10
  backtrack_iters: 10
  backtrack_coeff: null
  line_search: ours
  fvp: analytic
  fisher_stride: 1
  value_iters: 25
  value_l2: 0.001
  overlap_value_fits: false
  normalize_advantages: true
  hidden:
  - 128
  - 128
  activation: tanh
  log_std_init: 0.0
  dtype: float32
  direction_dtype: null
  pofd_lambda: 0.1
  dapg_lambda_0: 0.01
  dapg_lambda_1: 0.95
  bc_epochs: 50
  bc_lr: 0.001
  bc_batch_size: 64
  bc_std: null
guidance:
  type: demonstrations
  checkpoint: null
  path: /work/main/results/paper/work/bags/obstacle
  projection:
  - 0
  - 1
  - 2
  delta_0: 0.008
  alpha: 0.9
  k_delta: 30
  floor: 6.0e-07
  window: 10
  batch: reuse
  discriminator_lr: 0.0003
  discriminator_updates: 50
  discriminator_hidden:
  - 128
  - 128
  discriminator_cost: neg_log_b
  absorbing: true
  demo_episodes: reached
  max_demos: null
  demo_obs_columns: null
train:
  iterations: 160
  batch_size: 2048
  seed: 3
  eval_every: 1000000
  eval_episodes: 10
  eval_worker: false
  finish_episodes: true
  checkpoint_every: 1
  snapshot_every: 0
  progress: true
  tensorboard: true
  plot: true
  plot_interval: null

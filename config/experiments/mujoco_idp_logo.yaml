# LOGO on DelayedInvertedDoublePendulum-v5 (reward paid at the episode end), guided by
# demonstrations through a discriminator. Paper, table "Hyperparameters": delta_0 0.2,
# alpha 0.9, K_delta 5, batch 5000; 40 iterations as the authors' script.
name: idp_logo
env:
  id: DelayedInvertedDoublePendulum-v5
  eval_id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  name: logo
  max_kl: 0.01
guidance:
  type: demonstrations
  path: ../../data/demos/idp_behavior.npz
  delta_0: 0.2
  alpha: 0.9
  k_delta: 5
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5

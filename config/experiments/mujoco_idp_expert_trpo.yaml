# Expert: TRPO on the dense InvertedDoublePendulum-v5 reward (the paper's "Expert" baseline),
# same network and batch as LOGO. snapshot_every keeps partially trained policies, one of which
# becomes the behavior policy for our own demonstrations (scripts: benchmarks/logo_idp.py).
name: idp_expert_trpo
env:
  id: InvertedDoublePendulum-v5
  num_envs: 5
algorithm:
  name: trpo
  max_kl: 0.01
guidance:
  type: none
train:
  iterations: 40
  batch_size: 5000
  eval_every: 1
  eval_episodes: 5
  snapshot_every: 1

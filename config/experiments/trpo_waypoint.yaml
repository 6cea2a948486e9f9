# Baseline: TRPO on waypoint tracking with the sparse reward only (no guidance), PyBullet.
#   logo train config/experiments/trpo_waypoint.yaml
name: trpo_waypoint
env:
  id: logo_agent/BulletWaypoint-v0
  kwargs: {reward: sparse}
  num_envs: 4
  task: waypoint
algorithm:
  name: trpo
  max_kl: 0.01
train:
  iterations: 60
  batch_size: 2048
  eval_every: 1
  eval_episodes: 10

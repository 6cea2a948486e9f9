# The sub-optimal behavior policy pi_b for both TurtleBot tasks (paper, appendix F): TRPO on
# the hand-crafted dense reward in the low-fidelity kinematic simulator (no obstacle, 3-dim
# state). Trained only partially on purpose: it tracks waypoints, inefficiently, and it knows
# nothing of obstacles. The shipped copy is logo_agent/pretrained/waypoint_behavior.{pt,npz}.
#   logo train config/experiments/behavior_waypoint.yaml
name: behavior_waypoint
env:
  id: logo_agent/KinematicWaypoint-v0
  kwargs: {reward: dense}
  num_envs: 8
  task: waypoint
algorithm:
  name: trpo
  max_kl: 0.01          # delta (paper, table "Hyperparameters")
  gamma: 0.99
train:
  iterations: 9         # partial on purpose: ~88% success, 2.4x the time to goal of a
                        # fully trained policy in PyBullet (benchmarks/results/behavior_waypoint_bullet.json)
  batch_size: 2048      # paper: 2048 for the TurtleBot tasks
  seed: 0
  eval_every: 1
  eval_episodes: 20
  snapshot_every: 1

# LOGO on waypoint tracking with the sparse reward (+1 on reaching), in the in-process PyBullet
# TurtleBot3 (our Gazebo stand-in), guided by the shipped sub-optimal behavior policy (TRPO on
# the dense reward in the kinematic sim, config/experiments/behavior_waypoint.yaml).
# Paper, table "Hyperparameters": delta_0 0.01, alpha 0.95, K_delta 5, batch 2048.
# The learner node's default experiment.
#   logo train config/experiments/logo_waypoint.yaml
name: logo_waypoint
env:
  id: logo_agent/BulletWaypoint-v0
  kwargs: {reward: sparse}
  num_envs: 4
  task: waypoint
algorithm:
  name: logo
  max_kl: 0.01
guidance:
  type: policy
  checkpoint: ../../src/logo_agent/logo_agent/pretrained/waypoint_behavior.pt
  delta_0: 0.01
  alpha: 0.95
  k_delta: 5
  # With guidance.type demonstrations (the discriminator B): episodes end on reaching the
  # waypoint, so C = -log B >= 0 (the paper's form); log(1 - B) <= 0 would be a survival
  # bonus that steers away from the goal (measured: 0% after 20 iterations). 50 full-batch
  # steps per iteration: with one, B stays at 0.5 for the first 10 iterations.
  discriminator_cost: neg_log_b
  discriminator_updates: 50
  # Learn only from the recorded episodes that reached their goal. The behavior policy times
  # out on waypoints 0.3-0.7 m to the left (7 of 30 recorded episodes): its argmax alternates
  # the turns on the spot to either side for the whole 200 steps, and those 1400 of 4385
  # samples taught the discriminator-guided policy the same dither (LOGO from that bag, seeds
  # 0-1, 60 iterations, 30 / 50 argmax evaluation episodes: all episodes 70% / 77% success,
  # every failure a waypoint to the left with the robot turning at its start; sampled 90% /
  # 100%. reached: 100% / 98% argmax, 100% / 100% sampled).
  demo_episodes: reached
train:
  # From bags: logo_waypoint_demos.yaml, which trains 120 iterations (it says why).
  iterations: 60
  batch_size: 2048
  eval_every: 1
  eval_episodes: 10
  # Each iteration's 10 evaluation episodes run in a worker process while the next iteration
  # collects and updates (the same metrics rows). Measured on an idle 2-core machine
  # (waypoint, 8 iterations, two pairs of runs): 2.41 / 2.38 s per iteration against
  # 2.88 / 3.30 s evaluating in between. The pipeline, which evaluates only at the end and
  # runs two runs at a time, turns it off.
  eval_worker: true

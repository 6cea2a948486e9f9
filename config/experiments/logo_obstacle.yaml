# LOGO on obstacle avoidance with the sparse reward (+1 reaching, -1 collision), in the
# in-process PyBullet world with the fixed cylinder, guided by the waypoint behavior policy
# that never saw the lidar: the guidance sees only the first 3 state dims (censored, o(s)).
# Paper, table "Hyperparameters": delta_0 0.008, alpha 0.9, K_delta 5, batch 2048.
#   logo train config/experiments/logo_obstacle.yaml
name: logo_obstacle
env:
  id: logo_agent/BulletObstacle-v0
  kwargs: {reward: sparse}
  num_envs: 4
  task: obstacle
algorithm:
  name: logo
  max_kl: 0.01
guidance:
  type: policy
  checkpoint: ../../src/logo_agent/logo_agent/pretrained/waypoint_behavior.pt
  projection: [0, 1, 2]
  delta_0: 0.008
  alpha: 0.9
  # Guidance by pi_b (the paper's setting). From demonstrations: logo_obstacle_demos.yaml,
  # with K_delta 30 (it says why).
  k_delta: 5
  # With guidance.type demonstrations (the discriminator B): episodes end on reaching the
  # waypoint, so C = -log B >= 0 (the paper's form); log(1 - B) <= 0 would be a survival
  # bonus that steers away from the goal (measured: 0% after 20 iterations). 50 full-batch
  # steps per iteration: with one, B stays at 0.5 for the first 10 iterations.
  discriminator_cost: neg_log_b
  discriminator_updates: 50
  # Learn only from the recorded episodes that reached their goal: the behavior policy,
  # driven through the policy node, waits at its front stop in front of the cylinder until
  # most episodes time out, and those turns on the spot are not demonstrations of the task
  # (LOGO from bags, seeds 0-2, 80 iterations: 63% argmax success, 3% collisions with
  # `reached`; 12% and 0% with all episodes).
  demo_episodes: reached
train:
  # Where LOGO's argmax policy has stopped arcing into the cylinder (80 iterations leave it
  # nearly uniform; config/pipeline/paper.yaml gives the measurement).
  iterations: 160
  batch_size: 2048
  eval_every: 1
  eval_episodes: 10
  # Each iteration's 10 evaluation episodes run in a worker process while the next iteration
  # collects and updates (the same metrics rows). Measured on an idle 2-core machine
  # (waypoint, 8 iterations, two pairs of runs): 2.41 / 2.38 s per iteration against
  # 2.88 / 3.30 s evaluating in between. The pipeline, which evaluates only at the end and
  # runs two runs at a time, turns it off.
  eval_worker: true

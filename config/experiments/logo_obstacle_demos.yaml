# LOGO on obstacle avoidance from recorded demonstrations (demo_recorder bags of the
# behavior policy, censored to the first 3 state dims like pi_b) instead of the behavior
# policy: the discriminator B guides. The pipeline's `logo_demos` runs get these settings.
#   logo train config/experiments/logo_obstacle_demos.yaml --set guidance.path=BAG
base: logo_obstacle.yaml
name: logo_obstacle_demos
guidance:
  type: demonstrations
  checkpoint: null
  # The sparse return rises from about -0.7 to 0 in the first iterations as the policy stops
  # colliding by staying put, each rise decays delta_k, and with K_delta 5 it is down to
  # about 0.001 by iteration 30, before the discriminator has taught the drive to the goal.
  # LOGO from the censored bag, seeds 0-2, 80 iterations, 100 evaluation episodes: K_delta 5:
  # 37% +- 20 argmax, 72% +- 6 sampled success; K_delta 30: 55% +- 10 argmax, 93% +- 3
  # sampled, 4% +- 3 sampled collisions.
  k_delta: 30

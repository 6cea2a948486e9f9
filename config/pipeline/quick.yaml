# `logo pipeline --preset quick`: the README's main command. A subset of the paper preset
# sized to finish within 10 minutes on 2 cores. Costs measured on an idle 2-core machine, two
# runs at a time: about 1.1 s per waypoint and 1.6 s per obstacle iteration of 2048 PyBullet
# steps collecting, plus 0.2-1.2 s updating (TRPO to LOGO from bags); the demonstration bags
# are recorded in realtime (about 13 s per episode) while the runs that need none already
# train. Budget: waypoint LOGO (known pi_b), TRPO (sparse) and LOGO with the demonstration
# bags (discriminator) over 3 seeds, 20 iterations; obstacle LOGO (censored pi_b) over 3
# seeds and TRPO on seed 0, 60 iterations; 20 evaluation episodes (paper hyperparameters
# otherwise). No BC-TRPO, GAIL, POfD, expert TRPO or censored-demo runs: those are in
# paper.yaml. It shows the direction of the effect, not converged numbers.
name: quick
expected_minutes: 10
workers: 2
seeds: [0, 1, 2]
behavior_config: experiments/behavior_waypoint.yaml
eval: {episodes: 20, seed: 1000}
trajectory_waypoints: [[0.5, 1.0], [-0.3, 1.9], [0.6, 2.6]]
deployment: true
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml      # delta_0 0.01, alpha 0.95, K_delta 5, batch 2048
    iterations: 20
    methods: [logo, trpo, logo_demos]
    demo_episodes: 10
  obstacle:
    base: experiments/logo_obstacle.yaml      # delta_0 0.008, alpha 0.9, K_delta 5, batch 2048
    iterations: 60
    methods: [logo, trpo]
    method_seeds: {trpo: [0]}
    demo_episodes: 10
    # Through the obstacle's line: the behavior policy, which never saw it, drives into it.
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

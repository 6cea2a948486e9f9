# The paper preset's obstacle LOGO-from-censored-bags runs alone (same budget, bag, seeds and
# evaluation), with the pipeline's K_delta of 30 for them (k_delta_30/):
#   logo pipeline --preset results/paper/obstacle_demos/preset.yaml --out OUT
name: paper_obstacle_logo_demos
expected_minutes: 15
workers: 2
seeds: [0, 1, 2]
behavior_config: experiments/behavior_waypoint.yaml
eval: {episodes: 100, seed: 1000}
trajectory_waypoints: [[0.5, 1.0], [-0.3, 1.9], [0.6, 2.6]]
deployment: false
tasks:
  obstacle:
    base: experiments/logo_obstacle.yaml
    iterations: 80
    methods: [logo_demos]
    demo_episodes: 30
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

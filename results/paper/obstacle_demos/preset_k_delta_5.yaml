# The paper preset's obstacle LOGO-from-censored-bags runs alone (same budget, bag, seeds and
# evaluation), with the paper's K_delta of 5 (k_delta_5/; what the pipeline used before):
#   logo pipeline --preset results/paper/obstacle_demos/preset_k_delta_5.yaml --out OUT
name: paper_obstacle_logo_demos_k_delta_5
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
    method_overrides: {logo_demos: [guidance.k_delta=5]}
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

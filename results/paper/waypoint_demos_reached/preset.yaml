# The paper preset's waypoint LOGO-from-bags runs alone (same budget, bag, seeds and
# evaluation), after the waypoint experiment switched to demo_episodes: reached:
#   logo pipeline --preset results/paper/waypoint_demos_reached/preset.yaml --out OUT
name: paper_waypoint_logo_demos
expected_minutes: 20
workers: 2
seeds: [0, 1, 2]
behavior_config: experiments/behavior_waypoint.yaml
eval: {episodes: 100, seed: 1000}
trajectory_waypoints: [[0.5, 1.0], [-0.3, 1.9], [0.6, 2.6]]
deployment: false
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml
    iterations: 60
    methods: [logo_demos]
    demo_episodes: 30

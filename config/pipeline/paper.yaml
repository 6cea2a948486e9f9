# `logo pipeline --preset paper`: every method of the paper's TurtleBot experiments, 3 seeds,
# the experiment configs' full budgets (waypoint 24 runs x 60 iterations, LOGO from bags 120;
# obstacle 15 runs x 80 iterations), 30 demonstration episodes per task, 100 evaluation episodes. Measured: 66.9 min
# wall, 125.4 min CPU with 2 workers on a nearly idle 2-core machine (79.5 / 138.2 min on one
# shared with other work for its first 15 min; 92.4 / 145.7 min from a fresh clone, with the
# obstacle LOGO-from-bags runs at K_delta 30, on one shared for about 25 min). Resumable: re-running continues. Results:
# results/paper/.
name: paper
expected_minutes: 80
workers: 2
seeds: [0, 1, 2]
behavior_config: experiments/behavior_waypoint.yaml
eval: {episodes: 100, seed: 1000}
trajectory_waypoints: [[0.5, 1.0], [-0.3, 1.9], [0.6, 2.6]]
deployment: true
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml      # delta_0 0.01, alpha 0.95, K_delta 5, batch 2048
    iterations: 60
    methods: [logo, logo_demos, trpo, bc_trpo, dapg, gail, pofd, expert_trpo]
    # LOGO from the bags trains 120 iterations: its sampled policy reaches ~97% by 60, but
    # the argmax of one seed in three still drives past far-left waypoints there (76%, 69%
    # in two runs); from 60 to 120 the entropy falls from ~0.8 to ~0.4 nats and every seed
    # measured reached 100% argmax (src/logo_agent/README.md, "How long LOGO from bags
    # trains on the waypoint task").
    method_iterations: {logo_demos: 120}
    demo_episodes: 30
  obstacle:
    base: experiments/logo_obstacle.yaml      # delta_0 0.008, alpha 0.9, K_delta 5, batch 2048
    iterations: 80
    methods: [logo, logo_demos, trpo, gail, pofd]
    demo_episodes: 30
    # Through the obstacle's line: the behavior policy, which never saw it, drives into it.
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

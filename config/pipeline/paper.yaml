# `logo pipeline --preset paper`: every method of the paper's TurtleBot experiments, 10 seeds
# (0-9) per method, the experiment configs' full budgets (waypoint: 8 methods x 60
# iterations, LOGO from bags 120; obstacle: 5 methods x 80 iterations), 30 demonstration
# episodes per task, 100 evaluation episodes per seed. Measured at 3 seeds: 66.9 min wall, 125.4 min CPU with 2
# workers on a nearly idle 2-core machine (79.5 / 138.2 min on one shared with other work for
# its first 15 min; 92.4 / 145.7 min from a fresh clone, with the obstacle LOGO-from-bags runs
# at K_delta 30, on one shared for about 25 min); 10 seeds train 10/3 as many runs (about 7 h
# CPU, 3.5-4 h wall on 2 cores, estimated from the 3-seed runs). Resumable: re-running
# continues, so it may run in chunks (`--seeds 0-2`, then `--seeds 0-5`, ... reuse the runs
# done). Results: results/paper/.
name: paper
expected_minutes: 230
workers: 2
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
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

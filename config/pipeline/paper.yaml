# `logo pipeline --preset paper`: every method of the paper's TurtleBot experiments, 10 seeds
# (0-9) per method, 30 demonstration episodes per task, 100 evaluation episodes per seed.
# Budgets: waypoint 8 methods x 60 iterations (LOGO from bags 120), obstacle 5 methods x 160.
# About 9 CPU-hours; it resumes, so it runs in chunks: re-running continues from the runs
# done (`--seeds 0-2`, then `--seeds 0-9`, ... reuse them too). Results: results/paper/.
name: paper
expected_minutes: 300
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
    # LOGO from the bags trains 120 iterations: its policies narrow slowly, and a broad
    # policy's argmax can drive past far-side goals; at 120 all 10 seeds reach 100% argmax
    # (docs/ALGORITHM.md, "How long LOGO from bags trains on the waypoint task").
    method_iterations: {logo_demos: 120}
    demo_episodes: 30
  obstacle:
    base: experiments/logo_obstacle.yaml      # delta_0 0.008, alpha 0.9, K_delta 5, batch 2048
    # The paper gives no TurtleBot budget. At 80 iterations LOGO's policies are still nearly
    # uniform: sampled, they reach the goal, but their argmax arcs into the cylinder or
    # dithers on the spot; at 160 it has caught up (benchmarks/results/obstacle_budget.md).
    # Every obstacle method trains 160.
    iterations: 160
    methods: [logo, logo_demos, trpo, gail, pofd]
    demo_episodes: 30
    # The demonstrations are the behavior policy's, recorded where it was made: a world
    # without the cylinder (26 of 30 goals reached). Where the cylinder stands, 24 of 30
    # episodes record the policy node's front stop holding the robot in front of it, which
    # is the stop's doing, not what pi_b knows (the obstacle methods then learnt to dither).
    demo_world: empty
    # Through the obstacle's line: the behavior policy, which never saw it, drives into it.
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

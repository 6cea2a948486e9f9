# `logo pipeline --preset quick`: the README's main command. A subset of the paper preset
# sized to 15 CPU-minutes on 2 cores, with as many seeds as fit there: 5, the fewest that
# decide a target (logo_agent.experiments.stats.MIN_SEEDS). `--seeds 100-104` runs it on
# other seeds. Costs measured on an idle 2-core machine, two runs at a time: about 1.1 s per
# waypoint and 1.6 s per obstacle iteration of 2048 PyBullet steps collecting, plus 0.2-1.2 s
# updating (TRPO to LOGO from bags); the demonstration bags are recorded in realtime (about
# 13 s per episode) while the runs that need none already train. Budget, per target:
# - waypoint LOGO (known pi_b) and TRPO (sparse), 5 seeds, 20 iterations: final success and
#   sample efficiency (steps to 90% training success, area under the success curve), where
#   LOGO and sparse TRPO differ most at this budget;
# - obstacle LOGO (censored pi_b), 5 seeds, 60 iterations: success and collisions;
# - waypoint LOGO from the demonstration bags, one seed (20 iterations): the bag path end to
#   end; one seed decides nothing, so its target stays inconclusive here (paper.yaml judges it).
# No obstacle TRPO, BC-TRPO, GAIL, POfD, expert TRPO or obstacle runs from bags: those are in
# paper.yaml. 20 evaluation episodes per seed; 100 for the behavior policy, one policy whose
# collision rate gets a binomial interval over episodes (20 leave it inconclusive). Paper
# hyperparameters otherwise.
name: quick
expected_minutes: 10
workers: 2
seeds: [0, 1, 2, 3, 4]
behavior_config: experiments/behavior_waypoint.yaml
eval: {episodes: 20, behavior_episodes: 100, seed: 1000}
trajectory_waypoints: [[0.5, 1.0], [-0.3, 1.9], [0.6, 2.6]]
deployment: true
tasks:
  waypoint:
    base: experiments/logo_waypoint.yaml      # delta_0 0.01, alpha 0.95, K_delta 5, batch 2048
    iterations: 20
    methods: [logo, trpo, logo_demos]
    method_seeds: {logo_demos: [0]}
    demo_episodes: 10
  obstacle:
    base: experiments/logo_obstacle.yaml      # delta_0 0.008, alpha 0.9, K_delta 5, batch 2048
    iterations: 60
    methods: [logo]
    demo_episodes: 10
    # Through the obstacle's line: the behavior policy, which never saw it, drives into it.
    trajectory_waypoints: [[0.0, 1.0], [-0.4, 1.9], [0.3, 2.7]]

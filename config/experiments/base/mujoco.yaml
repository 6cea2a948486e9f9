# What every MuJoCo experiment shares (config/experiments/mujoco_*.yaml inherit it through
# their task's base: base/mujoco_TASK.yaml).
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
train:
  eval_episodes: 5

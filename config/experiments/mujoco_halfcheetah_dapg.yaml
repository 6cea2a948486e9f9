# DAPG (Rajeswaran et al. 2018): behavior cloning warm start, then the normalised natural
# policy gradient (delta = max_kl, no line search) augmented with the demonstrations,
# weight lambda_0 lambda_1^k max A (the DAPG paper's 0.1, 0.95). Full state only.
name: halfcheetah_dapg
env:
  id: SparseHalfCheetah-v5
  eval_id: HalfCheetah-v5
  num_envs: 8
algorithm:
  # float64, as the authors' code: with float32 every method learns slower on delayed IDP
  # (benchmarks/results/update_value_iters.md); --set algorithm.dtype=float32 for speed.
  dtype: float64
  name: dapg
  dapg_lambda_0: 0.1
  dapg_lambda_1: 0.95
guidance:
  type: demonstrations
  path: ../../data/mujoco_demos/HalfCheetah.npz
train:
  iterations: 2500
  batch_size: 20000
  eval_every: 5
  eval_episodes: 5

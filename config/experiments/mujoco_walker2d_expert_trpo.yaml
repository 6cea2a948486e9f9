# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
base: base/mujoco_walker2d.yaml
name: walker2d_expert_trpo
env:
  id: Walker2d-v5
  eval_id: null
algorithm:
  name: trpo
guidance:
  type: none
  path: null
train:
  snapshot_every: 25

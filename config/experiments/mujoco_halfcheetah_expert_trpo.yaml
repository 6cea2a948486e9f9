# Expert: TRPO on the dense reward. snapshot_every keeps partially trained policies
# (behavior policy candidates for `logo demos`).
base: base/mujoco_halfcheetah.yaml
name: halfcheetah_expert_trpo
env:
  id: HalfCheetah-v5
  eval_id: null
algorithm:
  name: trpo
guidance:
  type: none
  path: null
train:
  snapshot_every: 25

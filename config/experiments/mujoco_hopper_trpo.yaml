# TRPO on the sparse reward, no guidance (the paper's TRPO baseline).
base: base/mujoco_hopper.yaml
name: hopper_trpo
algorithm:
  name: trpo
guidance:
  type: none
  path: null

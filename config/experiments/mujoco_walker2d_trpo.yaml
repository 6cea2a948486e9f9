# TRPO on the sparse reward, no guidance (the paper's TRPO baseline).
base: base/mujoco_walker2d.yaml
name: walker2d_trpo
algorithm:
  name: trpo
guidance:
  type: none
  path: null

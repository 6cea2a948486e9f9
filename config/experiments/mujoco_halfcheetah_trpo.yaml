# TRPO on the sparse reward, no guidance (the paper's TRPO baseline).
base: base/mujoco_halfcheetah.yaml
name: halfcheetah_trpo
algorithm:
  name: trpo
guidance:
  type: none
  path: null

# BC-TRPO: behavior cloning warm start, then TRPO on the sparse reward.
base: base/mujoco_walker2d.yaml
name: walker2d_bc_trpo
algorithm:
  name: bc_trpo

# BC-TRPO: behavior cloning warm start, then TRPO on the sparse reward.
base: base/mujoco_hopper.yaml
name: hopper_bc_trpo
algorithm:
  name: bc_trpo

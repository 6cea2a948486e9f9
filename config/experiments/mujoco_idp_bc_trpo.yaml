# BC-TRPO: behavior cloning warm start, then TRPO on the sparse reward.
base: base/mujoco_idp.yaml
name: idp_bc_trpo
algorithm:
  name: bc_trpo

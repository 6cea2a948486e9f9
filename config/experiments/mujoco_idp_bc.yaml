# BC: behavior cloning only (evaluated every iteration, no RL updates).
base: base/mujoco_idp.yaml
name: idp_bc
algorithm:
  name: bc

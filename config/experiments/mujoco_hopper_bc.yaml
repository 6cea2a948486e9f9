# BC: behavior cloning only (evaluated every iteration, no RL updates).
base: base/mujoco_hopper.yaml
name: hopper_bc
algorithm:
  name: bc

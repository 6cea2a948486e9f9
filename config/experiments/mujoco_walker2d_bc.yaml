# BC: behavior cloning only (evaluated every iteration, no RL updates).
base: base/mujoco_walker2d.yaml
name: walker2d_bc
algorithm:
  name: bc

# BC: behavior cloning only (evaluated every iteration, no RL updates).
base: base/mujoco_halfcheetah.yaml
name: halfcheetah_bc
algorithm:
  name: bc

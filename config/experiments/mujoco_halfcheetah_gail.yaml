# GAIL: TRPO generator on the reward -log(1 - B(s, a)); environment reward unused.
base: base/mujoco_halfcheetah.yaml
name: halfcheetah_gail
algorithm:
  name: gail
guidance:
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false

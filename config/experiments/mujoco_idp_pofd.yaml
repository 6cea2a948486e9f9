# POfD: environment reward + lambda * -log(1 - B(s, a)).
base: base/mujoco_idp.yaml
name: idp_pofd
algorithm:
  name: pofd
guidance:
  # Measured without the absorbing state (termination here is falling; .npz without ends).
  absorbing: false

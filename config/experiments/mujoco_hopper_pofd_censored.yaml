# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 7 observation entries.
base: mujoco_hopper_pofd.yaml
name: hopper_pofd_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6]

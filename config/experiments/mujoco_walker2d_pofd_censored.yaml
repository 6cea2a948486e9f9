# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 10 observation entries.
base: mujoco_walker2d_pofd.yaml
name: walker2d_pofd_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]

# POfD: environment reward + lambda * -log(1 - B(s, a)).
# Censored: the discriminator sees o(s) = the first 14 observation entries.
base: mujoco_halfcheetah_pofd.yaml
name: halfcheetah_pofd_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]

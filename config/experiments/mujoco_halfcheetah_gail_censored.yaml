# GAIL: TRPO generator on the reward -log(1 - B(s, a)); environment reward unused.
# Censored: the discriminator sees o(s) = the first 14 observation entries.
base: mujoco_halfcheetah_gail.yaml
name: halfcheetah_gail_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]

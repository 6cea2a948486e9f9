# GAIL: TRPO generator on the reward -log(1 - B(s, a)); environment reward unused.
# Censored: the discriminator sees o(s) = the first 7 observation entries.
base: mujoco_hopper_gail.yaml
name: hopper_gail_censored
guidance:
  projection: [0, 1, 2, 3, 4, 5, 6]

# LOGO on waypoint tracking from recorded demonstrations (demo_recorder bags, an .npz or a
# Minari dataset) instead of the behavior policy: the discriminator B guides (C = -log B,
# logo_waypoint.yaml says why). The pipeline's `logo_demos` runs get these settings.
#   logo train config/experiments/logo_waypoint_demos.yaml --set guidance.path=BAG
base: logo_waypoint.yaml
name: logo_waypoint_demos
guidance:
  type: demonstrations
  checkpoint: null
train:
  # Its policies narrow slowly, and a broad policy's argmax can drive past far-side goals;
  # at 120 iterations all 10 seeds of the paper preset reach 100% (docs/ALGORITHM.md,
  # "How long LOGO from bags trains").
  iterations: 120

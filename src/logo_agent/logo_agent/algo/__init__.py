"""TRPO, LOGO and the baselines built on the same trust-region machinery."""

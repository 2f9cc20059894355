"""Baselines, one adapter module each, registered into `lwail.methods` on import."""

from baselines import imitation_methods, iqlearn, lwail_ppo, pwil, td3, wdail  # noqa: F401

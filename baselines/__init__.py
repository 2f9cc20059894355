"""Baselines, one adapter module each, registered into `lwail.methods` on import."""

from baselines import imitation_methods, lwail_ppo, td3  # noqa: F401

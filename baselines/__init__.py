"""Baselines, one adapter module each, registered into `lwail.methods` on import."""

from baselines import td3  # noqa: F401

"""Baselines, one adapter module each, registered into `lwail.methods` on import; those on the
`imitation` library through `imitation_optional`, since it may not be installed."""

from baselines import imitation_optional, iqlearn, lwail_ppo, pwil, td3, wdail  # noqa: F401

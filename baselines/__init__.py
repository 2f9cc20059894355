"""Baselines, one adapter module each, each listing its methods in `METHODS`;
`lwail.experiments.registry` gathers them. Those on the `imitation` library come through
`imitation_optional`, since it may not be installed."""

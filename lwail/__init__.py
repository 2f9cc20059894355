"""lwail: Latent Wasserstein Adversarial Imitation Learning, and the harness around it."""

__version__ = "0.1.0"

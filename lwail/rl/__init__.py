"""The RL parts Algorithm 1 is built from, each written plainly: TD3 (`td3`), the replay buffer
(`buffer`), the MLPs (`nets`), the Wasserstein critic and its loss (`critic`), the encoders phi
(`icvf`, `contrastive`, `encoders`), the reward sources TD3 learns from (`rewards`) and the
evaluation protocol every method shares (`evaluation`). `lwail.algorithm` puts them together."""

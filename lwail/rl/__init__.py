"""The RL parts Algorithm 1 is built from, each written plainly: TD3 (`td3`), the replay buffer
(`buffer`), the MLPs (`nets`), the Wasserstein critic and its loss (`critic`), the encoders phi
(`icvf`, `contrastive`, `embedding`) and the reward sources TD3 learns from (`rewards`). They
import nothing of this project but the plumbing beneath them (errors, files, bounds, the envs):
`lwail.fast` holds their faster equals, `lwail.training` runs them, `lwail.algorithm` puts them
together."""

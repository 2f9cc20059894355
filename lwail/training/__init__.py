"""How a run trains, built on the RL parts (`lwail.rl`) and their fast paths (`lwail.fast`): the
off-policy loop every TD3-based method runs (`loop`), the learner it builds (`learner`), the
evaluation protocol every method shares (`evaluation`), the encoder a run uses and where it
comes from (`encoders`), ICVF pretraining to its budget (`icvf_training`), the check that tells a
trained embedding from its init (`encoder_check`) and the project's own experts
(`expert_training`)."""

"""The fast paths of the RL parts, each beside the plain reference in `lwail.rl` that it is
tested equal to, and importing nothing above it. The off-policy loop that runs them
(`lwail.training.loop`) is what `lwail train` runs in place of
`lwail.algorithm.train_reference`, with the same numbers up to float rounding
(tests/test_lwail.py holds the two to one curve).

- `scoring`: phi(s), phi(s') cached by buffer position and each transition's reward with the
  critic version that scored it, so a replay batch re-scores only what the critic has not seen.
- `seed_buffers`: the K seeds' replay buffers as one tensor.
- `stacked`: K seeds' TD3 and critics as stacked networks, one batched matmul per layer.
- `stacked_icvf`: ICVF's ensemble as stacked networks (`lwail.training.icvf_training` trains it).
- `backprop`: TD3's gradients written out, which the loop opts into: faster than autograd's
  update, eager and compiled (bench/README.md, "Current numbers").
- `profiling`: the loop's stopwatch, for the benchmarks.

bench/README.md has what each piece buys and how it is measured.
"""

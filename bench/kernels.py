"""The pieces behind the loop's numbers, each beside its plain version in one run.

- `critic step`: one full-batch step of LWAIL's critic (ICVF phi's 256-wide embeddings, 4000
  expert and 4000 agent pairs, the paper's [64, 64] critic) with the gradient penalty taken
  after the first layer (`lwail.rl.critic.critic_loss`'s default) beside the plain penalty on
  the inputs (`penalty="plain"`, `lwail.rl.critic.gradient_penalty`).
- `matmul`: a (256, 256) x (256, 256) float32 matmul with bias, as TD3's hidden layer on a
  batch, at `matmul_precision` 'highest' and 'medium'.
- `td3 update`: TD3's update on Hopper-sized random batches with the hand-written gradients of
  `lwail.fast.backprop` (the fast loop's) beside autograd's (TD3's definition), eager and both
  compiled; compiled beside eager; and the update of 5 seeds stacked (`lwail.fast.stacked`),
  compiled beside eager.
- `scoring`: 5 seeds' replay batches scored whole from their cached embeddings, as on a GPU:
  each seed's source on its own batch, beside the 5 in one pass through the stacked critics
  (`lwail.fast.scoring.SeedRewards`); with the paper's critic and phi, and with both 16 units wide,
  which leaves what the ops cost the host.

The two sides alternate in blocks and the medians of the per-block ratios are reported, so that
a change of machine load during the run biases them less.

Usage: python bench/kernels.py [--threads 1] [--rounds 16] [--out bench/results]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.fast.backprop import HAND_GRADIENTS  # noqa: E402
from lwail.fast.scoring import CachedRewards, SeedRewards  # noqa: E402
from lwail.fast.seed_buffers import SeedBuffers  # noqa: E402
from lwail.fast.stacked import StackedTD3  # noqa: E402
from lwail.io import write_json, write_text  # noqa: E402
from lwail.rl.critic import (  # noqa: E402
    Critic,
    CriticConfig,
    critic_loss,
)
from lwail.rl.icvf import Phi  # noqa: E402
from lwail.rl.rewards import WassersteinReward  # noqa: E402
from lwail.rl.td3 import TD3, Batch, CompileMode, TD3Config  # noqa: E402
from lwail.runs import git_commit  # noqa: E402
from lwail.training.learner import matmul_precision  # noqa: E402


def alternate(
    plain: Callable[[], None], fast: Callable[[], None], rounds: int, per_block: int
) -> dict[str, float]:
    """Milliseconds per call of each side (medians over the blocks) and the median ratio."""
    for side in (plain, fast):
        for _ in range(3):
            side()
    times: dict[str, list[float]] = {"plain": [], "fast": []}
    for _ in range(rounds):
        for name, side in (("plain", plain), ("fast", fast)):
            start = time.perf_counter()
            for _ in range(per_block):
                side()
            times[name].append((time.perf_counter() - start) / per_block * 1e3)
    ratios = [p / f for p, f in zip(times["plain"], times["fast"], strict=True)]
    return {
        "plain_ms": round(statistics.median(times["plain"]), 3),
        "fast_ms": round(statistics.median(times["fast"]), 3),
        "speedup": round(statistics.median(ratios), 2),
    }


def critic_steps(rounds: int) -> dict[str, float]:
    torch.manual_seed(0)
    critic = Critic(state_dim=256)
    optimizer = torch.optim.Adam(critic.parameters(), lr=1e-3)
    x_expert, x_agent = torch.randn(4000, 512), torch.randn(4000, 512)
    generator = torch.Generator().manual_seed(0)

    def step(loss: torch.Tensor) -> None:
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    def plain() -> None:
        step(critic_loss(critic, x_expert, x_agent, 10.0, generator, penalty="plain")[0])

    def fast() -> None:
        step(critic_loss(critic, x_expert, x_agent, 10.0, generator)[0])

    return alternate(plain, fast, rounds, per_block=5)


def matmuls(rounds: int) -> dict[str, float]:
    x, weight, bias = torch.randn(256, 256), torch.randn(256, 256), torch.randn(256)

    def at(precision: str) -> Callable[[], None]:
        def run() -> None:
            with matmul_precision(precision):
                for _ in range(50):
                    torch.addmm(bias, x, weight)

        return run

    result = alternate(at("highest"), at("medium"), rounds, per_block=10)
    return {key: value / 50 if key.endswith("_ms") else value for key, value in result.items()}


def td3_agent(
    hand_gradients: bool = True,
    compile_mode: CompileMode | None = None,
    seed: int = 0,
    device: str = "cpu",
) -> TD3:
    """TD3 at the paper's sizes for Hopper's shapes, its networks and generator seeded."""
    torch.manual_seed(seed)
    return TD3(
        obs_dim=11,
        act_dim=3,
        max_action=1.0,
        config=TD3Config(),
        device=device,
        generator=torch.Generator(device=device).manual_seed(seed),
        hand_gradients=HAND_GRADIENTS if hand_gradients else None,
        compile_mode=compile_mode,
    )


def random_batch(seed: int, device: str = "cpu", size: int = 256) -> Batch:
    """A Hopper-sized batch of random transitions, none terminal."""
    g = torch.Generator(device=device).manual_seed(seed)
    rand = lambda *shape: torch.randn(shape, generator=g, device=device)  # noqa: E731
    return Batch(
        rand(size, 11),
        torch.rand(size, 3, generator=g, device=device) * 2 - 1,
        rand(size),
        rand(size, 11),
        torch.zeros(size, device=device),
    )


def td3_updates(
    plain: Callable[[Batch], object], fast: Callable[[Batch], object], rounds: int
) -> dict[str, float]:
    """Milliseconds per update of two learners' `update`s on the same Hopper-sized random
    batches."""
    batches = [random_batch(seed) for seed in range(20)]

    def updates(update: Callable[[Batch], object]) -> Callable[[], None]:
        def run() -> None:
            for batch in batches:
                update(batch)

        return run

    result = alternate(updates(plain), updates(fast), rounds, per_block=5)
    return {key: value / 20 if key.endswith("_ms") else value for key, value in result.items()}


def hand_gradients(rounds: int) -> dict[str, float]:
    plain, fast = td3_agent(hand_gradients=False), td3_agent()
    return td3_updates(plain.update, fast.update, rounds)


def compiled_hand_gradients(rounds: int) -> dict[str, float]:
    """Both compiled, as `compile=auto` runs them: autograd's update (TD3's definition) beside
    the hand-written gradients (the fast loop's)."""
    plain = td3_agent(hand_gradients=False, compile_mode="default")
    fast = td3_agent(compile_mode="default")
    return td3_updates(plain.update, fast.update, max(rounds // 2, 3))


def compiled_update(rounds: int) -> dict[str, float]:
    plain, fast = td3_agent(), td3_agent(compile_mode="default")
    return td3_updates(plain.update, fast.update, max(rounds // 2, 3))


def stacked(compile_mode: CompileMode | None, seeds: int = 5) -> Callable[[Batch], object]:
    """The update of `seeds` seeds stacked, each given the batch."""
    members = [td3_agent(compile_mode=compile_mode, seed=s) for s in range(seeds)]
    learner = StackedTD3(members, [m.generator for m in members])  # type: ignore[misc]
    return lambda batch: learner.update(Batch.stack([batch] * seeds))


def compiled_stacked_update(rounds: int) -> dict[str, float]:
    return td3_updates(stacked(None), stacked("default"), max(rounds // 4, 3))


def seed_scoring(
    rounds: int, hidden: tuple[int, ...], phi_hidden: tuple[int, ...], seeds: int = 5
) -> dict[str, float]:
    """Scoring `seeds` seeds' 256-pair batches from a 10k-transition buffer (about what the
    throughput loop holds), seed by seed beside in one pass."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    capacity, phi = 10_000, Phi(11, phi_hidden).requires_grad_(False)
    expert = rng.normal(size=(1000, 11)).astype(np.float32)
    sources = [
        CachedRewards(
            WassersteinReward(
                encoder=phi,
                config=CriticConfig(hidden=hidden),
                expert_obs=expert,
                expert_next_obs=expert,
                learning_starts=1,
                device="cpu",
                generator=torch.Generator().manual_seed(k),
            ),
            capacity,
            score_whole_batch=True,
        )
        for k in range(seeds)
    ]
    rewards = SeedRewards(sources)
    assert rewards.score_together
    buffers = SeedBuffers(seeds, 11, 3, capacity, "cpu")
    for _ in range(capacity):
        obs = rng.normal(size=(seeds, 11))
        index = buffers.position
        stored = buffers.add(obs, np.zeros((seeds, 3)), np.zeros(seeds), obs, [False] * seeds)
        rewards.observe(index, *stored)
    generators = [torch.Generator().manual_seed(k) for k in range(seeds)]
    batches = [buffers.sample(256, generators) for _ in range(20)]

    def seed_by_seed() -> None:
        for batch in batches:
            torch.stack([s.batch_rewards(batch.member(k)) for k, s in enumerate(sources)])

    def one_pass() -> None:
        for batch in batches:
            rewards.batch_rewards(batch)

    result = alternate(seed_by_seed, one_pass, rounds, per_block=5)
    return {key: value / 20 if key.endswith("_ms") else value for key, value in result.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=16)
    parser.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    critic = critic_steps(args.rounds)
    matmul = matmuls(args.rounds)
    gradients = hand_gradients(args.rounds)
    compiled_gradients = compiled_hand_gradients(args.rounds)
    compiled = compiled_update(args.rounds)
    compiled_stacked = compiled_stacked_update(args.rounds)
    scoring = {
        "paper critic and phi": seed_scoring(args.rounds, CriticConfig().hidden, (256, 256)),
        "16-unit critic and phi": seed_scoring(args.rounds, (16, 16), (16, 16)),
    }
    lines = [
        f"critic step (4000 + 4000 pairs): plain penalty {critic['plain_ms']:.1f} ms, after the "
        f"first layer {critic['fast_ms']:.1f} ms: {critic['speedup']:.2f}x",
        f"256x256x256 matmul: highest {matmul['plain_ms'] * 1e3:.0f} us, medium "
        f"{matmul['fast_ms'] * 1e3:.0f} us: {matmul['speedup']:.2f}x",
        f"TD3 update: autograd {gradients['plain_ms']:.2f} ms, hand-written gradients "
        f"{gradients['fast_ms']:.2f} ms: {gradients['speedup']:.2f}x",
        f"TD3 update, compiled: autograd {compiled_gradients['plain_ms']:.2f} ms, hand-written "
        f"gradients {compiled_gradients['fast_ms']:.2f} ms: {compiled_gradients['speedup']:.2f}x",
        f"TD3 update, hand-written gradients: eager {compiled['plain_ms']:.2f} ms, compiled "
        f"{compiled['fast_ms']:.2f} ms: {compiled['speedup']:.2f}x",
        f"5 seeds stacked, one update: eager {compiled_stacked['plain_ms']:.2f} ms, compiled "
        f"{compiled_stacked['fast_ms']:.2f} ms: {compiled_stacked['speedup']:.2f}x",
        *(
            f"5 seeds' batches scored whole, {name}: seed by seed {r['plain_ms']:.3f} ms, one "
            f"pass {r['fast_ms']:.3f} ms: {r['speedup']:.2f}x"
            for name, r in scoring.items()
        ),
    ]
    print("\n".join(lines))
    result = {
        "threads": args.threads,
        "rounds": args.rounds,
        "critic_step": critic,
        "matmul_256": matmul,
        "td3_update_hand_gradients": gradients,
        "td3_update_compiled_hand_gradients": compiled_gradients,
        "td3_update_compiled": compiled,
        "stacked_update_compiled": compiled_stacked,
        "seed_scoring_whole_batches": scoring,
        "commit": git_commit(),
        "torch": torch.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    out = Path(args.out)
    write_json(out / f"kernels-{args.threads}thread.json", result)
    write_text(out / f"kernels-{args.threads}thread.txt", "\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

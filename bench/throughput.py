"""Throughput of LWAIL's whole training loop beside two peers, measured in one run.

- `lwail`: the full loop on Hopper with the paper's hyperparameters (one TD3 update per env
  step, critic updates every 4000 steps, pseudo-rewards), timed after the warm-up phases.
- `sb3-td3`: Stable-Baselines3's TD3 with the same networks, batch and update ratio, on the
  true reward.
- `bare`: a plain PyTorch TD3 update loop (CleanRL style) on random data, no env: the
  practical ceiling of this machine.
- `lwail --seeds`: the same loop training `--seeds` seeds in one process (stacked TD3
  updates), per seed beside the separate loop above.
- `lwail`, compiled the other way: `compile=off` (the eager update), or `on` with
  `--compile off`.
- `lwail` and `sb3-td3` at reduced float32 matmul precision (opt-in `matmul_precision`):
  'medium' on CPU (bfloat16 products), 'high' on a GPU (TF32).
- `icvf`: ICVF pretraining (`train_icvf`: goal sampling from a random Hopper dataset, then the
  update), beside `icvf-bare`, the same update on one pre-sampled batch: its ceiling.

Only ratios within one run mean anything: absolute rates drift 2x with machine load. The bare
loop, SB3, LWAIL and its batched seeds are measured in turn `--rounds` times and each of their
ratios is the median of the rounds' ratios.

Usage: python bench/throughput.py [--device cpu|cuda] [--threads 1] [--steps 4000] [--seeds 5]
       [--rounds 3] [--peer-steps N] [--icvf-steps 500] [--compile on|off] [--out bench/results]
On a GPU machine: `bench/gpu.sh` (the wheels it needs: `bench/gpu_wheels.sh`).
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from lwail.experiments.registry import get_method  # noqa: E402
from lwail.fast.profiling import Stopwatch  # noqa: E402
from lwail.fast.scoring import CachedRewards  # noqa: E402
from lwail.io import write_json, write_text  # noqa: E402
from lwail.rl.icvf import Phi, save_encoder  # noqa: E402
from lwail.rl.nets import mlp  # noqa: E402
from lwail.runs import Run, git_commit  # noqa: E402
from lwail.tasks import get_task  # noqa: E402
from lwail.training.learner import matmul_precision  # noqa: E402
from lwail.training.loop import train_off_policy, train_off_policy_seeds  # noqa: E402

WARMUP = 10_000
"""The paper's uniform-random phase; the critic has pretrained (step 4000) before it ends."""


def lwail_loop(
    steps: int,
    workdir: Path,
    seeds: int = 1,
    compile: str = "off",
    device: str = "cpu",
    matmul_precision: str = "highest",
    overrides: dict[str, Any] | None = None,
    score_whole_batch: bool | None = None,
    phi_hidden: tuple[int, ...] = (256, 256),
) -> dict[str, Any]:
    """The whole LWAIL loop from step WARMUP + 1 to WARMUP + steps, with the section times;
    with `seeds` > 1, that many seeds in one process (`train_off_policy_seeds`), whose rate is
    env steps per second summed over the seeds. `compile`: the config's field ('off' is what a
    paper run on CPU does, 'on' what one on a GPU does). On a GPU the section times are those
    of the launches, not of the kernels. `overrides`: more config fields (dotted names).
    `score_whole_batch`: how the critic scores replay batches (default: as on `device`; True:
    as on a GPU, `lwail.rl.rewards.WassersteinReward`). `phi_hidden`: the encoder's layers (the
    paper's ICVF phi by default)."""
    from lwail.data.random import random_dataset

    task = get_task("hopper")
    # Speed does not depend on the encoder's training or the expert's quality: a fresh phi of
    # the paper's shape and a small random dataset standing in as "expert" pairs.
    encoder_path = workdir / "phi.pt"
    save_encoder(Phi(task.obs_dim, phi_hidden), encoder_path, {"purpose": "benchmark"})
    expert_id = random_dataset(task, size=2000, seed=1)
    method = get_method("lwail")
    configs = [
        method.config(
            "paper",
            task="hopper",
            seed=seed,
            total_steps=WARMUP + steps,
            eval_every=10 * (WARMUP + steps),
            eval_episodes=1,
            encoder=str(encoder_path),
            expert_dataset=expert_id,
            num_trajectories=None,
            compile=compile,
            device=device,
            matmul_precision=matmul_precision,
            # The critic's pretraining (2500 full-batch steps) ends before the timed window and
            # its length changes no timed work; shortened, the bench ends sooner.
            **{"critic.pretrain_steps": 100, **(overrides or {})},
        )
        for seed in range(seeds)
    ]
    runs = [Run(workdir / f"run{seeds}-{c.seed}", "lwail", {}, force=True) for c in configs]
    assert method.reward is not None
    rewards = [method.reward(config, run) for config, run in zip(configs, runs, strict=True)]
    if score_whole_batch is not None:
        for reward in rewards:
            assert isinstance(reward, CachedRewards)
            reward.score_whole_batch = score_whole_batch
    watch = Stopwatch(enabled=True, start_at=WARMUP + 1)
    if seeds == 1:
        train_off_policy(configs[0], rewards[0], runs[0], progress=False, watch=watch)
    else:
        train_off_policy_seeds(configs, rewards, runs, progress=False, watch=watch)
    rate = watch.steps * seeds / watch.elapsed
    sections = {k: v / watch.steps * 1e3 for k, v in watch.totals.items()}
    sections["other"] = watch.elapsed / watch.steps * 1e3 - sum(sections.values())
    return {"steps_per_s": rate, "ms_per_step": {k: round(v, 3) for k, v in sections.items()}}


def sb3_td3(steps: int, device: str = "cpu", precision: str = "highest") -> dict[str, float]:
    """SB3 TD3, same nets/batch/update ratio, timed over the last `steps` env steps, at float32
    matmul `precision`."""
    import gymnasium as gym
    from stable_baselines3 import TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    class Clock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.start = 0.0

        def _on_step(self) -> bool:
            if self.num_timesteps == WARMUP:
                self.start = time.perf_counter()
            return True

    env = gym.make("Hopper-v5")
    model = TD3(
        "MlpPolicy",
        env,
        learning_rate=3e-4,
        buffer_size=WARMUP + steps,
        learning_starts=4000,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        policy_delay=2,
        action_noise=NormalActionNoise(np.zeros(3), 0.1 * np.ones(3)),
        policy_kwargs={"net_arch": [256, 256]},
        device=device,
        seed=0,
    )
    clock = Clock()
    with matmul_precision(precision):
        model.learn(total_timesteps=WARMUP + steps, callback=clock)
    return {"steps_per_s": steps / (time.perf_counter() - clock.start)}


def bare_updates(
    updates: int, obs_dim: int = 11, act_dim: int = 3, device: str = "cpu"
) -> dict[str, float]:
    """A plain TD3 update loop on random data, as CleanRL writes it: the ceiling."""
    gen = torch.Generator(device=device).manual_seed(0)
    size = 100_000
    rand = lambda *shape: torch.randn(shape, generator=gen, device=device)  # noqa: E731
    obs, next_obs, actions, rewards = (
        rand(size, obs_dim),
        rand(size, obs_dim),
        rand(size, act_dim),
        rand(size),
    )
    actions, dones = actions.clamp(-1, 1), torch.zeros(size, device=device)
    actor = mlp(obs_dim, (256, 256), act_dim).to(device)
    q1 = mlp(obs_dim + act_dim, (256, 256), 1).to(device)
    q2 = mlp(obs_dim + act_dim, (256, 256), 1).to(device)
    actor_t, q1_t, q2_t = copy.deepcopy(actor), copy.deepcopy(q1), copy.deepcopy(q2)
    q_opt = torch.optim.Adam([*q1.parameters(), *q2.parameters()], lr=1e-3)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=3e-4)

    def step(i: int) -> None:
        idx = torch.randint(0, size, (256,), generator=gen, device=device)
        s, a, r, s2, d = obs[idx], actions[idx], rewards[idx], next_obs[idx], dones[idx]
        with torch.no_grad():
            noise = (torch.randn_like(a) * 0.2).clamp(-0.5, 0.5)
            a2 = (torch.tanh(actor_t(s2)) + noise).clamp(-1, 1)
            x2 = torch.cat([s2, a2], 1)
            target = r + 0.99 * (1 - d) * torch.min(q1_t(x2), q2_t(x2)).squeeze(-1)
        x = torch.cat([s, a], 1)
        loss = F.mse_loss(q1(x).squeeze(-1), target) + F.mse_loss(q2(x).squeeze(-1), target)
        q_opt.zero_grad()
        loss.backward()
        q_opt.step()
        if i % 2 == 0:
            actor_loss = -q1(torch.cat([s, torch.tanh(actor(s))], 1)).mean()
            actor_opt.zero_grad()
            actor_loss.backward()
            actor_opt.step()
            with torch.no_grad():
                for net, net_t in ((actor, actor_t), (q1, q1_t), (q2, q2_t)):
                    for p, p_t in zip(net.parameters(), net_t.parameters(), strict=True):
                        p_t.mul_(0.995).add_(p, alpha=0.005)

    for i in range(200):
        step(i)
    synchronize(device)
    start = time.perf_counter()
    for i in range(updates):
        step(i)
    synchronize(device)
    return {"updates_per_s": updates / (time.perf_counter() - start)}


def reduced_precision_rates(
    steps: int, workdir: Path, compile: str, device: str, precision: str
) -> dict[str, float]:
    """Env steps per second of LWAIL's loop and of SB3's TD3 at a reduced float32 matmul
    precision: the opt-in `matmul_precision`, with the peer given the same."""
    loop = lwail_loop(steps, workdir, compile=compile, device=device, matmul_precision=precision)
    return {"lwail": loop["steps_per_s"], "sb3": sb3_td3(steps, device, precision)["steps_per_s"]}


def per_round(ratios: list[float]) -> str:
    return "(" + ", ".join(f"{x:.2f}" for x in ratios) + ")"


def synchronize(device: str) -> None:
    """Wait for the GPU's queued kernels, so that a clock reading counts them."""
    if device == "cuda":
        torch.cuda.synchronize()


def icvf_rates(steps: int, device: str = "cpu") -> dict[str, float]:
    """ICVF gradient steps per second: `train_icvf` as `lwail icvf train` runs it, and the same
    update on one fixed batch (no sampling), each after 20 warm-up steps."""
    from lwail.data.demonstrations import transitions
    from lwail.data.random import collect_random
    from lwail.rl.icvf import ICVF, GoalSampler, ICVFConfig
    from lwail.training.icvf_training import train_icvf

    data = transitions(collect_random(get_task("hopper"), 20_000, seed=0))
    arrays = (data.observations, data.next_observations, data.trajectory_ends)
    config = ICVFConfig()
    train_icvf(*arrays, 20, config, device=device, progress=False)
    start = time.perf_counter()
    train_icvf(*arrays, steps, config, device=device, progress=False)
    loop = steps / (time.perf_counter() - start)
    model = ICVF(data.observations.shape[1], config).to(device)
    sampler = GoalSampler(*arrays, config, np.random.default_rng(0), device)
    batch = sampler.sample(config.batch_size)
    for _ in range(20):
        model.update(batch)
    synchronize(device)
    start = time.perf_counter()
    for _ in range(steps):
        model.update(batch)
    synchronize(device)
    bare = steps / (time.perf_counter() - start)
    return {"icvf_steps_per_s": loop, "icvf_bare_steps_per_s": bare}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, default=4000, help="measured env steps per loop")
    parser.add_argument(
        "--peer-steps",
        type=int,
        help="measured steps of the peers (SB3, the bare loop, LWAIL compiled the other way); "
        "default: --steps on CPU, --steps / 10 on a GPU",
    )
    parser.add_argument("--icvf-steps", type=int, default=500, help="measured ICVF steps")
    parser.add_argument("--seeds", type=int, default=5, help="seeds of the batched-seeds loop")
    parser.add_argument(
        "--skip-reduced",
        action="store_true",
        help="skip LWAIL and SB3 at reduced matmul precision (saves two warm-ups)",
    )
    parser.add_argument(
        "--rounds",
        type=int,
        help="rounds of the bare loop, SB3 and LWAIL in turn (default: 3 on CPU, 1 on a GPU)",
    )
    parser.add_argument(
        "--compile",
        choices=["on", "off"],
        default="on",
        help="torch.compile of LWAIL's update in its loops (default: on, what a paper run does "
        "under compile=auto); one more loop runs the other way",
    )
    parser.add_argument("--out", default=str(ROOT / "bench" / "results"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device, gpu = args.device, args.device == "cuda"
    if gpu and not torch.cuda.is_available():
        print("bench: --device cuda asked, but torch sees no CUDA device", file=sys.stderr)
        return 2
    log: list[str] = []

    def say(text: str) -> None:
        """Print a line now and keep it for the run's log file."""
        print(text, flush=True)
        log.append(text)

    peer_steps = args.peer_steps or (args.steps // 10 if gpu else args.steps)
    args.rounds = args.rounds or (1 if gpu else 3)
    # what a paper run does (compile="auto"), unless told, and the other way, for the record
    usual = args.compile
    other = "off" if usual == "on" else "on"
    # the reduced float32 matmul precision this device has: TF32 on a GPU, bfloat16 on CPU
    reduced = "high" if gpu else "medium"
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("MINARI_DATASETS_PATH", str(Path(tmp) / "minari"))
        os.environ.setdefault("LWAIL_CACHE", str(Path(tmp) / "cache"))
        say(
            f"bench on {device}: {args.steps} measured steps ({peer_steps} for the peers), "
            f"{args.threads} thread(s)",
        )
        # The bare loop, SB3, LWAIL and LWAIL's batched seeds are measured in turn, `--rounds`
        # times, and each ratio is the median of the rounds' ratios: a change of machine load
        # during the run (they drift by 10-15% over minutes here) then biases them less.
        rounds: list[dict[str, Any]] = []
        for r in range(1, args.rounds + 1):
            bare_r = bare_updates(peer_steps, device=device)["updates_per_s"]
            say(f"round {r}: bare TD3 update loop: {bare_r:.1f} updates/s")
            sb3_r = sb3_td3(peer_steps, device)["steps_per_s"]
            say(f"round {r}: SB3 TD3:              {sb3_r:.1f} env steps/s")
            lwail_r = lwail_loop(args.steps, Path(tmp), compile=usual, device=device)
            say(f"round {r}: LWAIL loop:           {lwail_r['steps_per_s']:.1f} env steps/s")
            batched_r = lwail_loop(
                args.steps // args.seeds, Path(tmp), seeds=args.seeds, compile=usual, device=device
            )["steps_per_s"]
            say(
                f"round {r}: LWAIL, {args.seeds} seeds in one process: {batched_r:.1f} env "
                "steps/s summed over the seeds"
            )
            rounds.append({"bare": bare_r, "sb3": sb3_r, "lwail": lwail_r, "batched": batched_r})
        lwail_rates = [r["lwail"]["steps_per_s"] for r in rounds]
        # the round whose LWAIL rate is the median gives the section times
        lwail = sorted((r["lwail"] for r in rounds), key=lambda x: x["steps_per_s"])[
            len(rounds) // 2
        ]
        lwail_rate = statistics.median(lwail_rates)
        sb3_rate = statistics.median(r["sb3"] for r in rounds)
        bare_rate = statistics.median(r["bare"] for r in rounds)
        over_sb3 = [r["lwail"]["steps_per_s"] / r["sb3"] for r in rounds]
        over_bare = [r["lwail"]["steps_per_s"] / r["bare"] for r in rounds]
        batched_rate = statistics.median(r["batched"] for r in rounds)
        batched_over_separate = [r["batched"] / r["lwail"]["steps_per_s"] for r in rounds]
        try:
            other_rate = lwail_loop(peer_steps, Path(tmp), compile=other, device=device)[
                "steps_per_s"
            ]
            say(f"LWAIL loop, compile={other}: {other_rate:.1f} env steps/s")
        except Exception as error:  # a side measurement (gpu.sh's fallback): keep the rest
            other_rate = float("nan")
            say(f"LWAIL loop, compile={other}: failed: {type(error).__name__}: {error}")
        at_reduced: dict[str, float] = {}
        if not args.skip_reduced:
            at_reduced = reduced_precision_rates(peer_steps, Path(tmp), usual, device, reduced)
            say(f"LWAIL loop, matmul_precision={reduced}: {at_reduced['lwail']:.1f} env steps/s")
            say(f"SB3 TD3, matmul_precision={reduced}: {at_reduced['sb3']:.1f} env steps/s")
        icvf = icvf_rates(args.icvf_steps, device)
        say(
            f"ICVF pretraining:     {icvf['icvf_steps_per_s']:.1f} steps/s "
            f"(same update, fixed batch: {icvf['icvf_bare_steps_per_s']:.1f})",
        )
    result = {
        "device": torch.cuda.get_device_name() if gpu else "cpu",
        "threads": args.threads,
        "measured_steps": args.steps,
        "peer_measured_steps": peer_steps,
        "lwail_compile": usual,
        "rounds": [
            {
                "bare_updates_per_s": round(r["bare"], 1),
                "sb3_td3_steps_per_s": round(r["sb3"], 1),
                "lwail_steps_per_s": round(r["lwail"]["steps_per_s"], 1),
                "batched_steps_per_s_summed": round(r["batched"], 1),
            }
            for r in rounds
        ],
        "lwail_steps_per_s": round(lwail_rate, 1),
        f"lwail_compile_{other}_steps_per_s": round(other_rate, 1),
        "sb3_td3_steps_per_s": round(sb3_rate, 1),
        "bare_updates_per_s": round(bare_rate, 1),
        "lwail_over_sb3": round(statistics.median(over_sb3), 3),
        "lwail_over_sb3_per_round": [round(x, 3) for x in over_sb3],
        "lwail_over_bare": round(statistics.median(over_bare), 3),
        "lwail_over_bare_per_round": [round(x, 3) for x in over_bare],
        f"lwail_compile_{other}_over_{usual}": round(other_rate / lwail_rate, 3),
        "lwail_ms_per_step": lwail["ms_per_step"],
        "lwail_minutes_per_1m_steps": round(1e6 / lwail_rate / 60, 1),
        "batched_seeds": args.seeds,
        "batched_steps_per_s_summed": round(batched_rate, 1),
        "batched_per_seed_over_separate": round(statistics.median(batched_over_separate), 3),
        "batched_per_seed_over_separate_per_round": [round(x, 3) for x in batched_over_separate],
        "icvf_steps_per_s": round(icvf["icvf_steps_per_s"], 1),
        "icvf_bare_steps_per_s": round(icvf["icvf_bare_steps_per_s"], 1),
        "icvf_over_bare": round(icvf["icvf_steps_per_s"] / icvf["icvf_bare_steps_per_s"], 3),
        "machine": {"host": platform.node(), "cpus": os.cpu_count(), "torch": torch.__version__},
        "commit": git_commit(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    lines = [
        f"LWAIL / SB3 TD3: {result['lwail_over_sb3']:.2f}x"
        + ("" if gpu else " (target >= 1.2)")
        + f", median of {per_round(over_sb3)}",
        f"LWAIL / bare loop: {result['lwail_over_bare']:.2f}"
        + ("" if gpu else " (target >= 0.85)")
        + f", median of {per_round(over_bare)}",
        f"LWAIL compile={other} / compile={usual}: "
        f"{result[f'lwail_compile_{other}_over_{usual}']:.2f}",
        "LWAIL ms per step: "
        + ", ".join(f"{k} {v:.2f}" for k, v in sorted(lwail["ms_per_step"].items())),
        f"LWAIL, {args.seeds} seeds batched / separate runs, per seed: "
        f"{result['batched_per_seed_over_separate']:.2f} (target >= 1), median of "
        f"{per_round(batched_over_separate)}",
        f"ICVF / its bare update: {result['icvf_over_bare']:.2f} "
        f"({result['icvf_steps_per_s']:.1f} vs {result['icvf_bare_steps_per_s']:.1f} steps/s)",
    ]
    if at_reduced:
        result.update(
            reduced_matmul_precision=reduced,
            lwail_reduced_steps_per_s=round(at_reduced["lwail"], 1),
            sb3_td3_reduced_steps_per_s=round(at_reduced["sb3"], 1),
            lwail_reduced_over_lwail=round(at_reduced["lwail"] / lwail_rate, 3),
            lwail_reduced_over_sb3=round(at_reduced["lwail"] / sb3_rate, 3),
            lwail_reduced_over_sb3_reduced=round(at_reduced["lwail"] / at_reduced["sb3"], 3),
        )
        lines.append(
            f"At matmul_precision={reduced}: LWAIL / LWAIL at highest "
            f"{result['lwail_reduced_over_lwail']:.2f}, / SB3 TD3 "
            f"{result['lwail_reduced_over_sb3']:.2f}x, / SB3 TD3 at {reduced} "
            f"{result['lwail_reduced_over_sb3_reduced']:.2f}x"
        )
    if gpu:
        lines += [
            f"LWAIL, one run on {result['device']}: {result['lwail_steps_per_s']:.1f} env steps/s "
            f"over {args.steps} steps (target >= 1000 on an H100); 1M steps: "
            f"{result['lwail_minutes_per_1m_steps']} min",
            f"LWAIL, {args.seeds} seeds: {result['batched_steps_per_s_summed']:.1f} env steps/s "
            "summed (target >= 4000 on an H100)",
        ]
    say("\n".join(lines))
    out = Path(args.out)
    name = f"throughput-{args.threads}thread" if not gpu else "throughput-cuda"
    write_json(out / f"{name}.json", result)
    write_text(out / f"{name}.txt", "\n".join(lines) + "\n")
    write_text(out / f"{name}.log", "\n".join(log) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""BC, GAIL and AIRL from the `imitation` library (B.4), and GAIL on frozen ICVF embeddings
(Table 8), adapted to this project's runs: same expert trajectory, evaluation and run folder.

Hyperparameters: imitation's tuned benchmark values for the task, read when the run starts
from the files imitation 1.0.1 ships, `imitation/scripts/config/tuned_hps/
{bc,gail,airl}_seals_{hopper,half_cheetah,walker,ant}_best_hp_eval.json` (its benchmarks, on
the seals versions of the tasks). Tasks it has no file for (maze2d) take the defaults of
imitation's own training scripts (`SCRIPT_DEFAULTS`). A config field left None takes that
value; a field set (a scale, `--set`) wins; the resolved config is what the run saves, with
`hyperparameters_from` naming the file.

GAIL and AIRL: SB3's PPO generator, reward nets with RunningNorm input normalization
(`BasicRewardNet`, `BasicShapedRewardNet`, imitation's default sizes), wrapped in
`NormalizedRewardNet(RunningNorm)` as imitation's reward ingredient does (AIRL's generator
sees the normalized reward; GAIL's -log(1 - D) does not pass through it). Discriminator:
imitation's default Adam, lr 1e-3. `allow_variable_horizon=True`: Hopper, Walker2d and Ant end
an episode when the robot falls, so episode lengths differ; imitation refuses that unless told.
One generator round is one PPO rollout followed by `n_disc_updates_per_round` discriminator
steps; training runs floor(total_steps / rollout_steps) rounds, and the curve's last step is
the true env step count.

Checkpoints (GAIL, AIRL, GAIL on ICVF): every evaluation at a rollout start, where every round
before it is complete, rewrites `<out>/checkpoint.pt` (`lwail.checkpoint`, weights-only;
not SB3's `save`, a zip that only unpickling reads): the PPO policy (its RunningNorm buffers) and
optimizer, its counters and recent episodes (`ppo_state`); the reward net (its RunningNorm
buffers, NormalizedRewardNet's) and the discriminator's Adam, the round counters, the generator
replay buffer, the expert draws' generator (`adversarial_state`); the curve and train rows;
torch's and numpy's global RNGs. The same command resumes at the next round: the curve has
every evaluation once and the rows before the checkpoint as they were. What differs from an
uninterrupted run: the VecEnv is rebuilt, so the episodes in progress at the checkpoint are cut
(neither logged nor learned from) and every env starts a new one, its reset seeded seed + i as
at the run's start; with shuffled expert epochs (a demo batch no larger than the expert pairs),
a new epoch starts and the rest of the one in progress is skipped. Every number after the
checkpoint is therefore another draw of the same config, not the uninterrupted run's.

BC is trained as imitation's benchmarks train it (scripts/train_imitation.py, `bc` command), with
the tuned file's batch size, Adam learning rate and l2 weight, for as many gradient batches as
the benchmark made. The file gives that budget as epochs (`bc.train_kwargs.n_epochs`: hopper,
half_cheetah and walker 20, ant 5) over the benchmark's demonstrations, which were 104 expert
episodes of seals' fixed 1000-step horizon (`BENCHMARK_DEMO_PAIRS`). An epoch is one shuffled
pass in whole batches (imitation's data loader drops the last partial one, algorithms/base.py
`make_data_loader`), so the benchmark trained n_epochs x floor(104_000 / batch_size) batches:
32_500 on hopper (batch 64), half_cheetah (64) and ant (5 epochs, batch 16), 65_000 on walker
(batch 32). That is the budget here, as `n_batches`. Our BC learns from the run's expert
trajectories (one, 1000 pairs, by default) as every other method does; the same 20 epochs over
those would be 300 batches, 108 times fewer than the benchmark's, and stop BC with its loss still
falling (docs/decisions/bc-budget.md). Tasks without a file take the script's
budget, 50_000 batches (it sets `n_batches` when the config gives neither `n_epochs` nor
`n_batches`). The quick and paper scales train that budget (demo and smoke set shorter ones); it
used to be total_steps batches, 200k at quick scale, which overfit the one trajectory.

BC's curve: `step` is the number of gradient batches done (imitation's own count, as in
train.csv). It is evaluated at batch 0 and then as often as the other methods at the run's
scale, total_steps // eval_every times (20 at quick scale, 100 at paper scale; the only use BC
makes of those two fields), evenly spread over its budget so that the last is at its end.

BC keeps no checkpoint: an interrupted BC run starts over from batch 0 when the same command
runs again, and its files are then an uninterrupted run's (tests/test_checkpoint.py). A whole
BC run takes seconds to a minute (5 to 56 s at quick scale in results/quick), mostly its
evaluations, and a resume could not be exact: `BC.train` starts a new shuffled epoch and its
own batch count, hence its logging, at each call.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import imitation
import numpy as np
import torch
from imitation.algorithms import bc
from imitation.algorithms.adversarial.airl import AIRL
from imitation.algorithms.adversarial.common import AdversarialTrainer
from imitation.algorithms.adversarial.gail import GAIL
from imitation.data import rollout, types
from imitation.data.wrappers import RolloutInfoWrapper
from imitation.rewards.reward_nets import (
    BasicRewardNet,
    BasicShapedRewardNet,
    NormalizedRewardNet,
    RewardNet,
)
from imitation.util import logger as imit_logger
from imitation.util import networks
from stable_baselines3.common import logger as sb3_logger
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import Tensor, nn
from torch.utils.data import DataLoader, RandomSampler

from baselines.common import (
    Activation,
    EvaluateOnRollouts,
    PPOConfig,
    TrainLog,
    check_ppo,
    make_ppo,
    make_venv,
    policy_kwargs,
    ppo_state,
    restore_ppo,
)
from lwail.bounds import BUDGET, NON_NEGATIVE, POSITIVE, FieldBounds, ScaleBudgets
from lwail.checkpoint import load_checkpoint, save_checkpoint
from lwail.config import EncoderConfig, RunConfig, to_dict, with_overrides
from lwail.data.demonstrations import expert_dataset_id, select_trajectories
from lwail.data.store import load_episodes
from lwail.errors import UserError
from lwail.methods import Method
from lwail.progress import Progress
from lwail.rl.embedding import embed
from lwail.runs import Run, check_finite
from lwail.tasks import Task, get_task
from lwail.training.encoders import encoder_for
from lwail.training.evaluation import Evaluations

TUNED_DIR = Path(imitation.__file__).parent / "scripts" / "config" / "tuned_hps"
SEALS_NAMES = {
    "Hopper-v5": "hopper",
    "HalfCheetah-v5": "half_cheetah",
    "Walker2d-v5": "walker",
    "Ant-v5": "ant",
}
"""Our env -> the seals task whose tuned file it takes (seals/X-v1 is X with a fixed horizon)."""

_SCRIPT_POLICY = {"net_arch": (32, 32), "activation": "tanh", "normalize_obs": False}
SCRIPT_DEFAULTS: dict[str, dict[str, Any]] = {
    "bc": {"batch_size": 32, "l2_weight": 3e-5, "lr": 4e-4, "n_batches": 50_000, **_SCRIPT_POLICY},
    "adversarial": {
        "demo_batch_size": 1024,
        "n_disc_updates_per_round": 4,
        "gen_replay_buffer_capacity": 2048,
        "normalize_reward": True,
        **{
            f"ppo.{key}": value
            for key, value in {
                "n_envs": 8,
                "rollout_steps": 2048,
                "batch_size": 64,
                "n_epochs": 10,
                "learning_rate": 3e-4,
                "gamma": 0.99,
                "gae_lambda": 0.95,
                "clip_range": 0.2,
                "ent_coef": 0.0,
                "vf_coef": 0.5,
                "max_grad_norm": 0.5,
                **_SCRIPT_POLICY,
            }.items()
        },
    },
}
"""imitation 1.0.1's script defaults: scripts/ingredients/bc.py (batch 32, l2 3e-5, Adam 4e-4;
no epochs or batches given, so scripts/train_imitation.py trains 50_000 batches);
scripts/config/train_adversarial.py (demo batch 1024, 4 disc updates, replay capacity = rollout);
scripts/ingredients/rl.py (PPO, rollout 2048, lr 3e-4, batch 64, 10 epochs, ent 0; the rest SB3's
defaults); scripts/ingredients/policy.py (FeedForward32Policy: 32-32 tanh, no normalization);
scripts/ingredients/reward.py (output RunningNorm); scripts/ingredients/environment.py (8 envs)."""

BC_BUDGET = ("n_epochs", "n_batches")
"""BC's two ways to give its budget (`BC.train`); exactly one is used."""
BENCHMARK_DEMO_PAIRS = 104 * 1000
"""The expert pairs imitation's BC benchmarks trained on, for each of the four tasks: 104
episodes (benchmarking/results/logs_example_bc_seals_{hopper,half_cheetah,walker,ant}_bhp.csv in
imitation's repository, expert_return_summary "(n=104)", n_expert_demos=None: all of them) of
seals' fixed horizon, 1000 steps (seals/X-v0 registers X-v3's max_episode_steps and never ends
an episode early)."""
UNDETACHED_LOSS = "Converting a tensor with requires_grad=True to a scalar"
"""The start of torch's warning at imitation's `float(loss)`, filtered around `BC.train`."""

_PPO_KEYS = (
    "batch_size",
    "n_epochs",
    "learning_rate",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
)


@dataclass(frozen=True)
class BCConfig(RunConfig):
    """BC (imitation's `bc.BC`). None: imitation's tuned value for the task (module doc)."""

    batch_size: int | None = None
    """Expert pairs per gradient batch (hopper's file: 64)."""
    lr: float | None = None
    """Adam learning rate (hopper's file: 7.17e-4)."""
    l2_weight: float | None = None
    """L2 penalty on the policy's weights (hopper's file: 1.36e-6)."""
    ent_weight: float = 1e-3
    """Entropy bonus weight: `bc.BC`'s default (no tuned file sets it)."""
    net_arch: tuple[int, ...] | None = None
    """Policy hidden sizes (every tuned file: FeedForward32Policy, 32-32)."""
    activation: Activation | None = None
    normalize_obs: bool | None = None
    """NormalizeFeaturesExtractor(RunningNorm) on the policy's input (every tuned file)."""
    n_epochs: int | None = None
    """BC's budget as passes over the run's expert pairs (`BC.train(n_epochs=...)`), when set;
    None: the budget is n_batches."""
    n_batches: int | None = None
    """BC's budget in gradient batches (`BC.train(n_batches=...)`). None: the batches of
    imitation's benchmark for the task (module doc; hopper: 20 epochs x 1625 = 32_500), unless
    n_epochs is set."""
    log_every: int = 500
    """Batches between BC's loss logs (imitation's `log_interval`, its benchmarks' 500). Logging
    only: training is the same."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "demo": {"n_batches": 5_000},
        "smoke": {"batch_size": 16, "n_batches": 200, "log_every": 100},
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(
            ("batch_size", "lr", "net_arch", "n_epochs", "n_batches", "log_every"), POSITIVE
        ),
        **dict.fromkeys(("l2_weight", "ent_weight"), NON_NEGATIVE),
    }


@dataclass(frozen=True)
class AdversarialConfig(RunConfig):
    """GAIL or AIRL (imitation's). None: imitation's tuned value for the task (module doc)."""

    ppo: PPOConfig = field(default_factory=PPOConfig)
    """The generator (hopper's GAIL file: 8 envs x 512 steps, minibatch 512, 20 epochs, lr
    4.4e-5, gamma 0.995, GAE 0.98, clip 0.1, 64-64 ReLU, normalized observations)."""
    demo_batch_size: int | None = None
    """Expert samples per discriminator step (as many generator samples join them). Larger
    than the expert set (one trajectory vs a tuned 2048 or 8192): drawn with replacement."""
    gen_replay_buffer_capacity: int | None = None
    """Generator transitions the discriminator samples from (the latest ones)."""
    n_disc_updates_per_round: int | None = None
    normalize_reward: bool | None = None
    """Wrap the reward net in NormalizedRewardNet(RunningNorm) (every tuned file)."""

    SCALE_BUDGETS: ClassVar[ScaleBudgets] = {
        "smoke": {
            "demo_batch_size": 32,
            "gen_replay_buffer_capacity": 250,
            "n_disc_updates_per_round": 2,
        },
    }
    FIELD_BOUNDS: ClassVar[FieldBounds] = {
        **dict.fromkeys(("demo_batch_size", "n_disc_updates_per_round"), POSITIVE),
        "gen_replay_buffer_capacity": BUDGET,
    }


@dataclass(frozen=True)
class GAILICVFConfig(AdversarialConfig, EncoderConfig):
    """GAIL whose discriminator sees frozen ICVF embeddings of s and s' (Table 8); GAIL's tuned
    values; the encoder as LWAIL's."""


# --- hyperparameters ---------------------------------------------------------------------------


def _policy_fields(policy: dict[str, Any], source: str) -> dict[str, Any]:
    """A tuned file's policy section as (net_arch, activation, normalize_obs)."""
    cls = policy["policy_cls"]
    name = cls if isinstance(cls, str) else cls["py/type"].rsplit(".", 1)[-1]
    kwargs = policy.get("policy_kwargs", {})
    if name == "FeedForward32Policy":
        arch, activation = [32, 32], "tanh"
    elif name == "MlpPolicy":
        spec = kwargs.get("net_arch", [{"pi": [64, 64], "vf": [64, 64]}])
        arch = spec[0]["pi"] if isinstance(spec[0], dict) else spec
        if isinstance(spec[0], dict) and spec[0]["vf"] != arch:
            raise ValueError(f"{source}: policy and value nets differ in size")
        fn = kwargs.get("activation_fn", {"py/type": "torch.nn.Tanh"})["py/type"]
        activation = {"ReLU": "relu", "Tanh": "tanh"}[fn.rsplit(".", 1)[-1]]
    else:
        raise ValueError(f"{source}: unexpected policy class {name}")
    extractor = kwargs.get("features_extractor_class", {}).get("py/type", "")
    return {
        "net_arch": tuple(arch),
        "activation": activation,
        "normalize_obs": extractor.endswith("NormalizeFeaturesExtractor"),
    }


def tuned_hyperparameters(algorithm: str, task: Task) -> tuple[dict[str, Any], str]:
    """imitation's values of `algorithm` ('bc', 'gail', 'airl') for `task`, keyed by our config
    fields (dotted for `ppo`), and where they come from."""
    group = "bc" if algorithm == "bc" else "adversarial"
    seals = SEALS_NAMES.get(task.env_id)
    if seals is None:
        return SCRIPT_DEFAULTS[group], "imitation 1.0.1 script defaults (no tuned file)"
    path = TUNED_DIR / f"{algorithm}_seals_{seals}_best_hp_eval.json"
    source = f"imitation 1.0.1 scripts/config/tuned_hps/{path.name}"
    data = json.loads(path.read_text())
    policy = _policy_fields(data["policy"], source)
    if group == "bc":
        hp = data["bc"]
        if not hp["optimizer_cls"]["py/type"].endswith(".Adam"):
            raise ValueError(f"{source}: expected Adam")
        epochs, batches = (hp["train_kwargs"][key] for key in BC_BUDGET)
        if batches is not None or epochs is None:
            raise ValueError(f"{source}: expected a budget in epochs")
        return {
            "batch_size": hp["batch_size"],
            "lr": hp["optimizer_kwargs"]["lr"],
            "l2_weight": hp["l2_weight"],
            # the benchmark's batches: its epochs over its own demonstrations (module doc)
            "n_batches": epochs * (BENCHMARK_DEMO_PAIRS // hp["batch_size"]),
            **policy,
        }, source
    rl = data["rl"]
    if not rl["rl_cls"]["py/type"].endswith(".PPO"):
        raise ValueError(f"{source}: expected a PPO generator")
    ppo = {
        "n_envs": 8,  # the files leave num_vec at the environment ingredient's default
        "rollout_steps": rl["batch_size"],
        **{key: rl["rl_kwargs"][key] for key in _PPO_KEYS},
        **policy,
    }
    algo = data["algorithm_kwargs"]
    return {
        "demo_batch_size": algo["demo_batch_size"],
        "gen_replay_buffer_capacity": algo["gen_replay_buffer_capacity"],
        "n_disc_updates_per_round": algo["n_disc_updates_per_round"],
        "normalize_reward": data["reward"]["normalize_output_layer"] is not None,
        **{f"ppo.{key}": value for key, value in ppo.items()},
    }, source


def resolve(config: Any, values: dict[str, Any]) -> Any:
    """`config` with each field that is None (dotted keys reach nested configs) from `values`."""

    def unset(key: str) -> bool:
        target = config
        for name in key.split("."):
            target = getattr(target, name)
        return target is None

    return with_overrides(config, {key: value for key, value in values.items() if unset(key)})


def resolved(config: Any, algorithm: str, task: Task, run: Run, skip: Iterable[str] = ()) -> Any:
    """Resolve `config` against imitation's values, but for the fields in `skip`, and make the
    run save the result."""
    values, source = tuned_hyperparameters(algorithm, task)
    config = resolve(config, {key: value for key, value in values.items() if key not in skip})
    run.record_config({**to_dict(config), "hyperparameters_from": source})
    return config


# --- data and logging --------------------------------------------------------------------------


def expert_trajectories(config: RunConfig, task: Task) -> list[types.Trajectory]:
    """The run's expert episodes (the data layer's rule: 1 = best of the first 10) as
    imitation `Trajectory`s with actions; `terminal` where the episode really ended."""
    if config.subsample != 1:
        raise UserError(
            "the imitation baselines learn from whole trajectories; run them unsubsampled "
            "(the paper does, B.2)"
        )
    episodes = load_episodes(expert_dataset_id(task, config.expert_dataset), task)
    return [
        types.Trajectory(
            obs=ep.observations, acts=ep.actions, infos=None, terminal=bool(ep.terminations[-1])
        )
        for ep in select_trajectories(episodes, config.num_trajectories, config.trajectory_pool)
    ]


def expert_batches(
    trajectories: list[types.Trajectory], batch_size: int, generator: torch.Generator
) -> list[types.Trajectory] | Iterable[types.TransitionMapping]:
    """What the adversarial trainer samples expert batches from: the trajectories themselves
    (imitation's shuffled epochs, shuffled by torch's global RNG) if they hold `batch_size`
    pairs, else batches drawn with replacement by `generator` (imitation refuses a batch larger
    than the data; it draws the generator half from its replay buffer with replacement too)."""
    transitions = rollout.flatten_trajectories(trajectories)
    if len(transitions) >= batch_size:
        return trajectories
    sampler = RandomSampler(
        transitions,
        replacement=True,
        num_samples=batch_size,
        generator=generator,
    )
    return DataLoader(
        transitions,
        batch_size=batch_size,
        sampler=sampler,
        collate_fn=types.transitions_collate_fn,
    )


def library_logger(folder: str, output: TrainLog) -> imit_logger.HierarchicalLogger:
    """imitation's logger with one output, the run's train log (nothing printed or written
    elsewhere; `folder` holds only its empty per-context directories)."""
    return imit_logger.HierarchicalLogger(sb3_logger.Logger(folder, [output]), format_strs=[])


# --- BC ----------------------------------------------------------------------------------------


def evaluation_batches(n_batches: int, evaluations: int) -> list[int]:
    """The batch counts after which BC is evaluated (batch 0 aside): `evaluations` points
    evenly spread over `n_batches`, the last at the end; every batch if there are fewer."""
    return sorted({-(-n_batches * i // evaluations) for i in range(1, evaluations + 1)})


def finite_loss(
    loss: Callable[..., bc.BCTrainingMetrics], step: Callable[[], int]
) -> Callable[..., bc.BCTrainingMetrics]:
    """imitation's BC loss, checked finite at every batch (`step()` is the batch's number): its
    logger reports one batch in `log_every`, and a diverged policy must not be evaluated."""

    def checked(*args: Any) -> bc.BCTrainingMetrics:
        metrics = loss(*args)
        check_finite({"bc/loss": metrics.loss.item()}, step(), "BC")
        return metrics

    return checked


def train_bc(config: BCConfig, run: Run, progress: bool = True) -> None:
    """imitation's `BC.train` over the budget's batches (module doc), evaluated on the schedule
    of `evaluation_batches`; the curve's step is gradient batches. No checkpoint: a rerun on
    an interrupted run's folder starts over (module doc)."""
    task = get_task(config.task)
    own_budget = config.n_epochs is not None or config.n_batches is not None
    # a budget given by the scale or --set replaces imitation's whole, not one half of it
    config = resolved(config, "bc", task, run, skip=BC_BUDGET if own_budget else ())
    if config.log_every <= 0:
        raise UserError("log_every must be a positive integer")
    if (config.n_epochs is None) == (config.n_batches is None):
        raise UserError("BC's budget is n_epochs or n_batches: set one, not both")
    budget = config.n_epochs if config.n_epochs is not None else config.n_batches
    if not isinstance(budget, int) or budget <= 0:
        raise UserError(f"BC's budget must be a positive integer, got {budget!r}")
    trajectories = expert_trajectories(config, task)
    pairs = sum(len(t.acts) for t in trajectories)
    assert config.batch_size is not None and config.net_arch and config.activation
    if pairs < config.batch_size:
        raise UserError(f"the expert data has {pairs} pairs, fewer than batch_size")
    # imitation's loader drops each epoch's last partial batch
    total = budget * (pairs // config.batch_size) if config.n_epochs is not None else budget
    due = set(evaluation_batches(total, max(config.total_steps // config.eval_every, 1)))
    env = task.make_env()
    policy = ActorCriticPolicy(
        env.observation_space,
        env.action_space,
        lr_schedule=lambda _: 1.0,  # SB3 requires one; BC builds its own optimizer
        **policy_kwargs(config.net_arch, config.activation, bool(config.normalize_obs)),
    )
    batches = 0
    with tempfile.TemporaryDirectory() as folder:
        trainer = bc.BC(
            observation_space=env.observation_space,
            action_space=env.action_space,
            rng=np.random.default_rng(config.seed),
            policy=policy,
            demonstrations=trajectories,
            batch_size=config.batch_size,
            optimizer_cls=torch.optim.Adam,
            optimizer_kwargs={"lr": config.lr},
            ent_weight=config.ent_weight,
            l2_weight=config.l2_weight,
            device=config.device,
            custom_logger=library_logger(folder, TrainLog(run, lambda: batches + 1, "BC")),
        )
        trainer.loss_calculator = finite_loss(trainer.loss_calculator, lambda: batches + 1)
        bar = Progress(total, f"{task.name} s{config.seed}", progress, "batch")
        evaluations = Evaluations(config, task, run, bar)
        run.begin()
        evaluations.sb3(0, trainer.policy)

        def on_batch_end() -> None:
            nonlocal batches
            batches += 1
            bar.advance_to(batches)
            if batches in due:
                evaluations.sb3(batches, trainer.policy)

        with warnings.catch_warnings():
            # imitation 1.0.1 logs its loss as float(loss) without detaching it: torch warns,
            # harmlessly, on the first log of every run.
            warnings.filterwarnings("ignore", message=UNDETACHED_LOSS, category=UserWarning)
            trainer.train(
                n_epochs=config.n_epochs,
                n_batches=config.n_batches,
                on_batch_end=on_batch_end,
                log_interval=config.log_every,
                progress_bar=False,
            )
    assert batches == total, f"imitation's BC trained {batches} batches, not {total}"
    evaluations.finish()


# --- GAIL, AIRL, GAIL on ICVF ------------------------------------------------------------------


class EmbeddedPairRewardNet(RewardNet):
    """A state-only discriminator on a frozen encoder: (s, s') -> [phi(s), phi(s')] ->
    RunningNorm -> MLP -> logit, i.e. BasicRewardNet(use_action=False, use_next_state=True)
    with phi in front. phi gets no gradient; its weights are part of the module only so that
    it moves with it to a device."""

    def __init__(
        self,
        observation_space: gym.Space,
        action_space: gym.Space,
        *,
        encoder: nn.Module,
        hid_sizes: tuple[int, ...] = (32, 32),
    ) -> None:
        super().__init__(observation_space, action_space)
        self.encoder = encoder.requires_grad_(False)
        self.mlp = networks.build_mlp(
            in_size=2 * encoder.dim,
            hid_sizes=hid_sizes,
            squeeze_output=True,
            normalize_input_layer=networks.RunningNorm,
        )

    def forward(self, state: Tensor, action: Tensor, next_state: Tensor, done: Tensor) -> Tensor:
        """(B, obs) states and next states -> (B,) logits (action and done unused)."""
        x = torch.cat([embed(self.encoder, state), embed(self.encoder, next_state)], dim=1)
        return self.mlp(x)


RewardNetFactory = Callable[[Any, Task, gym.Space, gym.Space], RewardNet]
"""(resolved config, task, observation space, action space) -> the discriminator's net."""


def make_trainer(
    config: AdversarialConfig,
    task: Task,
    algorithm: type[AdversarialTrainer],
    reward_net: RewardNet,
    trajectories: list[types.Trajectory],
    custom_logger: imit_logger.HierarchicalLogger,
    log_dir: str,
    expert_rng: torch.Generator,
) -> AdversarialTrainer:
    """imitation's GAIL or AIRL with its PPO generator on the task's VecEnv (resolved config);
    `expert_rng` draws expert batches where they are drawn with replacement (`expert_batches`)."""
    assert config.ppo.n_envs is not None and config.demo_batch_size is not None
    venv = make_venv(task, config.ppo.n_envs, config.seed, RolloutInfoWrapper)
    learner = make_ppo(config.ppo, venv, config.seed, config.device)
    if config.normalize_reward:
        reward_net = NormalizedRewardNet(reward_net, networks.RunningNorm)
    return algorithm(
        demonstrations=expert_batches(trajectories, config.demo_batch_size, expert_rng),
        demo_batch_size=config.demo_batch_size,
        venv=venv,
        gen_algo=learner,
        reward_net=reward_net,
        n_disc_updates_per_round=config.n_disc_updates_per_round,
        gen_replay_buffer_capacity=config.gen_replay_buffer_capacity,
        custom_logger=custom_logger,
        log_dir=log_dir,
        allow_variable_horizon=True,  # Hopper, Walker2d and Ant end episodes when they fall
    )


REPLAY_KEYS = ("obs", "acts", "next_obs", "dones")
"""The columns of imitation's generator replay buffer that the discriminator reads; a
checkpoint keeps these (its `infos` column holds objects, which no weights-only file can)."""


def adversarial_state(trainer: AdversarialTrainer, expert_rng: torch.Generator) -> dict[str, Any]:
    """What a checkpoint keeps of imitation's trainer beside its PPO (`ppo_state`): the reward
    net (GAIL's logit wrapper around it, the RunningNorm buffers of its input and of
    NormalizedRewardNet) and the discriminator's optimizer, the round counters, the filled rows
    of the generator replay buffer, the recent returns behind `ep_rew_wrapped_mean`, the expert
    draws' generator. imitation has no state_dict for these; its private fields are read."""
    replay = trainer._gen_replay_buffer._buffer
    return {
        "reward_net": trainer.reward_train.state_dict(),
        "disc_optimizer": trainer._disc_opt.state_dict(),
        "global_step": trainer._global_step,
        "disc_step": trainer._disc_step,
        "replay": {
            "arrays": {key: torch.from_numpy(replay._arrays[key].copy()) for key in REPLAY_KEYS},
            "n_data": replay._n_data,
            "idx": replay._idx,
        },
        "wrapped_returns": [float(r) for r in trainer.venv_wrapped.episode_rewards],
        "expert_rng": expert_rng.get_state(),
    }


def restore_adversarial(
    trainer: AdversarialTrainer, expert_rng: torch.Generator, state: dict[str, Any]
) -> None:
    """Put `adversarial_state`'s state into a fresh trainer of the same config. The expert
    batches' endless iterator starts a new pass: with shuffled epochs (`expert_batches`), the
    rest of the epoch in progress is skipped."""
    trainer.reward_train.load_state_dict(state["reward_net"])
    trainer._disc_opt.load_state_dict(state["disc_optimizer"])
    trainer._global_step, trainer._disc_step = state["global_step"], state["disc_step"]
    replay = trainer._gen_replay_buffer._buffer
    for key, value in state["replay"]["arrays"].items():
        replay._arrays[key][...] = value.numpy()
    replay._n_data, replay._idx = state["replay"]["n_data"], state["replay"]["idx"]
    trainer.venv_wrapped.episode_rewards.extend(state["wrapped_returns"])
    expert_rng.set_state(state["expert_rng"])


def train_adversarial(
    config: AdversarialConfig,
    run: Run,
    progress: bool,
    algorithm: type[AdversarialTrainer],
    reward_net: RewardNetFactory,
) -> None:
    """Rounds of imitation's `AdversarialTrainer.train` (1.0.1, adversarial/common.py), without
    its own bar: a PPO rollout and update, then the discriminator steps; evaluations at rollout
    starts (`EvaluateOnRollouts`), each saving a checkpoint, and after the last round. A folder
    holding a checkpoint resumes at the round after it (module doc: what differs)."""
    task = get_task(config.task)
    config = resolved(config, "airl" if algorithm is AIRL else "gail", task, run)
    check_ppo(config.ppo, config.total_steps)
    for name in ("demo_batch_size", "gen_replay_buffer_capacity", "n_disc_updates_per_round"):
        value = getattr(config, name)
        if not isinstance(value, int) or value <= 0:
            raise UserError(f"{name} must be a positive integer, got {value!r}")
    trajectories = expert_trajectories(config, task)
    env = task.make_env()
    net = reward_net(config, task, env.observation_space, env.action_space)
    expert_rng = torch.Generator().manual_seed(config.seed)
    steps = 0
    with tempfile.TemporaryDirectory() as folder:
        logger = library_logger(folder, TrainLog(run, lambda: steps, "GAIL/AIRL"))
        trainer = make_trainer(
            config, task, algorithm, net, trajectories, logger, folder, expert_rng
        )
        learner = trainer.gen_algo
        evaluated = None
        if run.begin(resumable=True):  # the folder's checkpoint
            state = load_checkpoint(run, None)
            restore_ppo(learner, state["ppo"])
            restore_adversarial(trainer, expert_rng, state["adversarial"])
            evaluated = state["step"]
        done = learner.num_timesteps
        bar = Progress(config.total_steps, f"{task.name} s{config.seed}", progress, done=done)
        evaluations = Evaluations(config, task, run, bar)

        def checkpoint(step: int) -> None:
            parts = {
                "ppo": ppo_state(learner),
                "adversarial": adversarial_state(trainer, expert_rng),
            }
            save_checkpoint(run, step, None, parts)

        trainer.gen_callback = CallbackList(
            [
                trainer.gen_callback,
                EvaluateOnRollouts(evaluations, config.eval_every, checkpoint, evaluated),
            ]
        )
        rounds = config.total_steps // trainer.gen_train_timesteps
        for _ in range(done // trainer.gen_train_timesteps, rounds):
            trainer.train_gen(trainer.gen_train_timesteps)
            for _ in range(trainer.n_disc_updates_per_round):
                with networks.training(trainer.reward_train):
                    trainer.train_disc()
            steps = learner.num_timesteps
            trainer.logger.dump(steps)
        evaluations.sb3(learner.num_timesteps, learner.policy)
    evaluations.finish()


def gail_net(config: Any, task: Task, obs_space: gym.Space, act_space: gym.Space) -> RewardNet:
    return BasicRewardNet(obs_space, act_space, normalize_input_layer=networks.RunningNorm)


def airl_net(config: Any, task: Task, obs_space: gym.Space, act_space: gym.Space) -> RewardNet:
    return BasicShapedRewardNet(obs_space, act_space, normalize_input_layer=networks.RunningNorm)


def icvf_net(
    config: GAILICVFConfig, task: Task, obs_space: gym.Space, act_space: gym.Space
) -> RewardNet:
    encoder = encoder_for(config, task)
    return EmbeddedPairRewardNet(obs_space, act_space, encoder=encoder)


def train_gail(config: AdversarialConfig, run: Run, progress: bool = True) -> None:
    train_adversarial(config, run, progress, GAIL, gail_net)


def train_airl(config: AdversarialConfig, run: Run, progress: bool = True) -> None:
    train_adversarial(config, run, progress, AIRL, airl_net)


def train_gail_icvf(config: GAILICVFConfig, run: Run, progress: bool = True) -> None:
    train_adversarial(config, run, progress, GAIL, icvf_net)


METHODS = (
    Method("bc", BCConfig, train_bc, "BC (imitation), tuned hyperparameters (B.4)"),
    Method("gail", AdversarialConfig, train_gail, "GAIL (imitation), PPO generator (B.4)"),
    Method("airl", AdversarialConfig, train_airl, "AIRL (imitation), PPO generator (B.4)"),
    Method(
        "gail-icvf",
        GAILICVFConfig,
        train_gail_icvf,
        "GAIL with a state-only discriminator on frozen ICVF embeddings (Table 8)",
    ),
)

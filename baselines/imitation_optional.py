"""The methods of `baselines.imitation_methods`, whether or not `imitation` is installed.

`imitation` is no declared dependency: its metadata pins gymnasium~=0.29 and SB3~=2.2.1, older
than ours, so pip would refuse it beside them; `make setup` installs it without them. Where it is
missing (a plain `pip install .`), its methods stay listed, as stand-ins that say in one line how
to install it.
"""

from dataclasses import dataclass
from typing import Any

from lwail.config import RunConfig
from lwail.errors import UserError
from lwail.methods import Method
from lwail.runs import Run

IMITATION_METHODS = {
    "bc": "BC (imitation), tuned hyperparameters (B.4)",
    "gail": "GAIL (imitation), PPO generator (B.4)",
    "airl": "AIRL (imitation), PPO generator (B.4)",
    "gail-icvf": "GAIL with a state-only discriminator on frozen ICVF embeddings (Table 8)",
}
"""The methods of `baselines.imitation_methods`, as it lists them."""
INSTALL_IMITATION = "pip install --no-deps imitation==1.0.1"


def imitation_missing(method: str) -> UserError:
    return UserError(
        f"{method} needs the imitation library, not installed here: {INSTALL_IMITATION} "
        "(without its dependencies: it pins older gymnasium and SB3, yet runs on lwail's)"
    )


@dataclass(frozen=True)
class NeedsImitation(Method):
    """A method of `baselines.imitation_methods` where `imitation` is not installed: listed,
    but building its config (where every use of a method starts) says how to install it."""

    def config(self, scale: str = "paper", **fields: Any) -> Any:
        raise imitation_missing(self.name)


def _train_without_imitation(config: Any, run: Run, progress: bool) -> None:
    raise imitation_missing(run.method)


def imitation_methods() -> tuple[Method, ...]:
    """The real methods where `imitation` imports, else their stand-ins."""
    try:
        from baselines import imitation_methods
    except ModuleNotFoundError as missing:
        if missing.name != "imitation":
            raise
        return tuple(
            NeedsImitation(name, RunConfig, _train_without_imitation, description)
            for name, description in IMITATION_METHODS.items()
        )
    return imitation_methods.METHODS


METHODS = imitation_methods()

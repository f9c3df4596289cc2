"""Gaussian MLP actor and MLP critic, with the observation normaliser in front of both, and the
critic predicting values in units of running return statistics (value normalisation, as rl_games:
returns of a 60 Hz task with rewards near 10 reach several hundred).

The actor outputs the action mean `mu(o)`; its standard deviation is a learned state-independent
parameter (`log_std`), so the entropy bonus acts on it directly; initialised per action dimension
from the action space's exploration noise (`mdp.actions.exploration_std`), or at one value for all
(`NetworkConfig.init_log_std`; ManipTrans's rl_games config: -1). Sizes: observation (N, O), actions (N, A).

**Log-probabilities of the executed action** (`NetworkConfig.clipped_log_prob`, default on): the
environment clips actions to [-1, 1], so a sample beyond a bound *is* the bound; its log-probability
is that of the clipped mass, `log Φ((μ - 1) / sigma)` (resp. `log Φ((-1 - μ) / sigma)`), and the Gaussian
density inside (Fujita & Maeda 2018, "Clipped Action Policy Gradient": unbiased, lower variance).
Why: with the plain density, a mean beyond a bound gets gradients of pure noise (the reward no longer
depends on it), scaled by 1/sigma; at the small sigma of this task (0.03-0.1) they swamp the bound loss and
the mean random-walks away. Measured on GRAB `cubesmall_lift` (Panda, both methods): after evaluation
SR 1.0 at epochs 300-650, the finger mean drifted to |μ| up to 22 (beyond 1 in 82-92 % of states),
the wrist-z mean to 6.7, and evaluation SR fell to 0 for good from epoch 700. With the clipped mass,
a saturated dimension's gradient vanishes instead.
"""

from __future__ import annotations

import dataclasses
import itertools

import torch
from torch import Tensor, nn
from torch.distributions import Normal

from unibyd.errors import UniBYDError
from unibyd.mdp.normalise import ObsNormaliser


class CheckpointError(UniBYDError, ValueError):
    """A checkpoint does not fit this version's model or this run's spaces."""


def load_model(model: nn.Module, state: dict, source: object) -> None:
    """`model.load_state_dict(state)` with a clear error naming `source` when they do not fit."""
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        first = str(e).strip().splitlines()[1:2] or [str(e)]
        raise CheckpointError(f"{source}: the checkpoint does not fit this model ({first[0].strip()})") from None


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Network sizes and initialisation."""

    actor: tuple[int, ...] = (512, 256, 128)
    """Hidden layer widths of the actor (ELU)."""
    critic: tuple[int, ...] = (512, 256, 128)
    """Hidden layer widths of the critic (ELU)."""
    init_log_std: float | None = None
    """Initial log standard deviation of every action dimension (ManipTrans: -1); None (default): per
    dimension from the action space's exploration noise in physical units (`mdp.actions.exploration_std`)."""
    clipped_log_prob: bool = True
    """Log-probabilities of the action as the environment executes it (clipped to [-1, 1]; see the
    module docstring); False: the plain Gaussian density (CleanRL's, rl_games's)."""


def mlp(sizes: tuple[int, ...], out: int, gain: float) -> nn.Sequential:
    """An ELU MLP `sizes[0] -> ... -> out`, orthogonal weights, last layer scaled by `gain`."""
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        lin = nn.Linear(a, b)
        nn.init.orthogonal_(lin.weight, gain=2**0.5)
        nn.init.zeros_(lin.bias)
        layers += [lin, nn.ELU()]
    last = nn.Linear(sizes[-1], out)
    nn.init.orthogonal_(last.weight, gain=gain)
    nn.init.zeros_(last.bias)
    return nn.Sequential(*layers, last)


def clipped_log_prob(dist: Normal, action: Tensor, low: float = -1.0, high: float = 1.0) -> Tensor:
    """Per-dimension log-probability (N, A) of `clip(action, low, high)` under `dist`: the Gaussian
    log-density inside the bounds, `log P(a >= high) = log Φ((μ - high) / sigma)` at or beyond `high`,
    `log P(a <= low) = log Φ((low - μ) / sigma)` at or beyond `low`."""
    mu, sigma = dist.loc, dist.scale
    at_high = torch.special.log_ndtr((mu - high) / sigma)
    at_low = torch.special.log_ndtr((low - mu) / sigma)
    return torch.where(action >= high, at_high, torch.where(action <= low, at_low, dist.log_prob(action)))


class ActorCritic(nn.Module):
    """`pi(a | o) = N(mu(o), diag(exp(log_std))^2)` and `V(o)`, on normalised observations."""

    def __init__(
        self,
        obs_size: int,
        action_size: int,
        norm_mask: Tensor,
        cfg: NetworkConfig = NetworkConfig(),
        init_std: Tensor | None = None,
    ):
        """`init_std` (action_size,): the initial standard deviation where `cfg.init_log_std` is None
        (0.37, ManipTrans's, when both are None)."""
        super().__init__()
        self.normaliser = ObsNormaliser(norm_mask)
        self.actor = mlp((obs_size, *cfg.actor), action_size, gain=0.01)
        self.critic = mlp((obs_size, *cfg.critic), 1, gain=1.0)
        if cfg.init_log_std is not None or init_std is None:
            log_std = torch.full((action_size,), -1.0 if cfg.init_log_std is None else cfg.init_log_std)
        else:
            log_std = torch.as_tensor(init_std, dtype=torch.float32).log()
        self.log_std = nn.Parameter(log_std.clone())
        self.value_normaliser = ObsNormaliser(torch.ones(1, dtype=torch.bool), clip=1e9)
        self.clipped = cfg.clipped_log_prob

    def log_prob(self, dist: Normal, action: Tensor) -> Tensor:
        """Per-dimension log-probability (N, A) of `action` (N, A): of the executed (clipped) action
        with `NetworkConfig.clipped_log_prob`, else the Gaussian density."""
        return clipped_log_prob(dist, action) if self.clipped else dist.log_prob(action)

    def mean(self, obs: Tensor) -> Tensor:
        """The action mean `mu` (N, A) at raw observations (N, O) (the deterministic policy)."""
        return self.actor(self.normaliser(obs))

    def distribution(self, obs: Tensor) -> tuple[Normal, Tensor]:
        """The action distribution and its mean `mu` (N, A) at raw observations (N, O)."""
        mu = self.mean(obs)
        return Normal(mu, self.log_std.exp().expand_as(mu)), mu

    def normalised_value(self, obs: Tensor) -> Tensor:
        """The critic's output (N,): `V(o)` in units of the running return statistics."""
        return self.critic(self.normaliser(obs)).squeeze(-1)

    def value(self, obs: Tensor) -> Tensor:
        """`V(o)` (N,) in reward units."""
        return self.denormalise_value(self.normalised_value(obs))

    def normalise_value(self, v: Tensor) -> Tensor:
        return self.value_normaliser(v[:, None])[:, 0]

    def denormalise_value(self, v: Tensor) -> Tensor:
        vn = self.value_normaliser
        return v * torch.sqrt(vn.var[0].to(v.dtype) + vn.eps) + vn.mean[0].to(v.dtype)

    @torch.no_grad()
    def act(self, obs: Tensor, deterministic: bool = False) -> tuple[Tensor, Tensor, Tensor]:
        """(action, log-probability, value) at observations (N, O); the mean when `deterministic`."""
        dist, mu = self.distribution(obs)
        action = mu if deterministic else dist.sample()
        return action, self.log_prob(dist, action).sum(-1), self.value(obs)


class ResidualActorCritic(ActorCritic):
    """ManipTrans's second stage: a frozen base policy (its hand-only imitator) plus a learned
    residual, `mu(o) = mu_base(o_base) + mu_res(o)`, with the residual's own normaliser, critic and
    standard deviation. `o_base` is the observation with the columns the base never saw (the object's,
    `base_columns` False) set to zero, as in its hand-only training. The residual's last layer starts
    at 0.01 gain: at first the policy is the imitator."""

    base_columns: Tensor

    def __init__(self, base: ActorCritic, base_columns: Tensor, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.base = base
        self.base.requires_grad_(False)
        self.register_buffer("base_columns", base_columns.clone().bool())

    def mean(self, obs: Tensor) -> Tensor:
        with torch.no_grad():
            base = self.base.mean(torch.where(self.base_columns, obs, torch.zeros_like(obs)))
        return base + self.actor(self.normaliser(obs))

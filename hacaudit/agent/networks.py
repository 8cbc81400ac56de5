"""Small MLPs for actors and critics, and a numpy copy of an actor for fast acting."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from hacaudit.numerics import matmul


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    last = in_dim
    for h in hidden:
        layers += [nn.Linear(last, h), nn.ReLU()]
        last = h
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Deterministic policy: normalised input -> action in [-1, 1]^n."""

    def __init__(self, in_dim: int, action_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.net = mlp(in_dim, action_dim, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(x))

    def forward_preact(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(action, pre-tanh output)."""
        u = self.net(x)
        return torch.tanh(u), u


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0  #: SAC's log std is clamped to this range
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


class GaussianActor(nn.Module):
    """SAC's squashed Gaussian policy: tanh(mean + std * eps); deterministically tanh(mean).

    One MLP gives the mean and the log std of each action dimension (in that order).
    """

    def __init__(self, in_dim: int, action_dim: int, hidden: tuple[int, ...]):
        super().__init__()
        self.action_dim = action_dim
        self.net = mlp(in_dim, 2 * action_dim, hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(x)[..., : self.action_dim])

    def forward_preact(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(deterministic action, pre-tanh mean)."""
        u = self.net(x)[..., : self.action_dim]
        return torch.tanh(u), u

    def sample(self, x: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, its log-density, pre-tanh mean), reparameterised: the gradient flows
        through the action."""
        out = self.net(x)
        mean, log_std = out[..., : self.action_dim], out[..., self.action_dim:].clamp(LOG_STD_MIN, LOG_STD_MAX)
        eps = torch.randn(mean.shape, generator=gen)
        u = mean + log_std.exp() * eps
        # log N(u; mean, std) minus log|d tanh(u)/du| = log(1 - tanh(u)^2), written stably
        log_jac = 2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))
        logp = (-0.5 * eps.pow(2) - log_std - _HALF_LOG_2PI - log_jac).sum(dim=-1)
        return torch.tanh(u), logp, mean


class Critic(nn.Module):
    """``n_heads`` independent Q(x, a) networks evaluated together.

    The heads' weights are stacked and each layer is one batched matmul, which
    on a CPU with one thread costs little more than a single network: here the
    time of a small update goes to per-operation overhead, not arithmetic.
    """

    def __init__(self, in_dim: int, action_dim: int, hidden: tuple[int, ...], n_heads: int = 2):
        super().__init__()
        sizes = (in_dim + action_dim, *hidden, 1)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / fan_in**0.5  # the default init of nn.Linear
            self.weights.append(nn.Parameter(torch.empty(n_heads, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(n_heads, 1, fan_out).uniform_(-bound, bound)))
        # The same parameters as plain tuples: a ParameterList's indexing and iteration cost
        # more per update than its smallest layers (loading a state dict copies into them)
        self._w, self._b = tuple(self.weights), tuple(self.biases)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Q of every head: shape (n_heads, batch)."""
        return self._heads(x, a, self._w, self._b)

    def judge(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Q of every head with the weights held fixed, for the actor's loss: the gradient
        flows to ``a`` (and ``x``) only. The same values and input gradients as
        :meth:`forward`, without the weight gradients the actor's step would throw away
        (two of a SAC update's 18 large matrix products)."""
        return self._heads(x, a, [w.detach() for w in self._w], [b.detach() for b in self._b])

    @staticmethod
    def _heads(x: torch.Tensor, a: torch.Tensor, weights, biases) -> torch.Tensor:
        h = torch.cat([x, a], dim=-1).unsqueeze(0).expand(len(weights[0]), -1, -1)
        last = len(weights) - 1
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = torch.relu(h)
        return h.squeeze(-1)


class NumpyActor:
    """A frozen numpy copy of an :class:`Actor` or a :class:`GaussianActor`.

    One-state inference in numpy is several times faster than in torch, and the
    agent queries its policies once per env step and K times per plan. The matmuls
    are :func:`hacaudit.numerics.matmul` (the same bits on any CPU with AVX2).
    """

    def __init__(self, actor: Actor | GaussianActor):
        linears = [m for m in actor.net if isinstance(m, nn.Linear)]
        self.weights = [m.weight.detach().numpy().astype(np.float64).T.copy() for m in linears]
        self.biases = [m.bias.detach().numpy().astype(np.float64).copy() for m in linears]
        #: a GaussianActor's action size (its last layer also gives the log std); else None
        self.gaussian = actor.action_dim if isinstance(actor, GaussianActor) else None

    def _out(self, x: np.ndarray) -> np.ndarray:
        h = x
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = matmul(h, w) + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The deterministic action(s)."""
        h = self._out(x)
        return np.tanh(h if self.gaussian is None else h[..., : self.gaussian])

    def sample(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A GaussianActor's random action: tanh(mean + std * eps), eps drawn from ``rng``."""
        if self.gaussian is None:
            raise TypeError("a deterministic actor has no action distribution to sample")
        h = self._out(x)
        n = self.gaussian
        std = np.exp(np.clip(h[..., n:], LOG_STD_MIN, LOG_STD_MAX))
        return np.tanh(h[..., :n] + std * rng.standard_normal(std.shape))

"""Small MLPs for actors and critics, and a numpy copy of an actor for fast acting."""

from __future__ import annotations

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

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Q of every head: shape (n_heads, batch)."""
        h = torch.cat([x, a], dim=-1).unsqueeze(0).expand(len(self.weights[0]), -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = torch.relu(h)
        return h.squeeze(-1)


class NumpyActor:
    """A frozen numpy copy of an :class:`Actor`.

    One-state inference in numpy is several times faster than in torch, and the
    agent queries its policies once per env step and K times per plan.
    """

    def __init__(self, actor: Actor):
        linears = [m for m in actor.net if isinstance(m, nn.Linear)]
        self.weights = [m.weight.detach().numpy().astype(np.float64).T.copy() for m in linears]
        self.biases = [m.bias.detach().numpy().astype(np.float64).copy() for m in linears]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        h = x
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = matmul(h, w) + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return np.tanh(h)

"""hacaudit's Adam (hacaudit/agent/optim.py) gives torch.optim.Adam(fused=True)'s bits and state."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest
import torch

from hacaudit.agent.optim import Adam


def net() -> torch.nn.Module:
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.ReLU(), torch.nn.Linear(16, 3))


def steps(model: torch.nn.Module, opt, n: int, seed: int = 1, skip_last_every: int = 0) -> None:
    """``n`` steps on random batches; with ``skip_last_every`` = k, every k-th step gives the
    last layer no gradient (its weight and bias are left out of the loss)."""
    gen = torch.Generator().manual_seed(seed)
    for i in range(n):
        x = torch.randn(32, 5, generator=gen)
        opt.zero_grad()
        if skip_last_every and i % skip_last_every == 0:
            loss = model[0](x).pow(2).mean()
        else:
            loss = model(x).pow(2).mean()
        loss.backward()
        opt.step()


class TorchAdam(torch.optim.Adam):
    def __init__(self, params, lr):
        super().__init__(params, lr=lr, fused=True)

    def zero_grad(self):
        super().zero_grad(set_to_none=True)


def same(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters()))


def same_state(ours: dict, theirs: dict) -> bool:
    if ours["state"].keys() != theirs["state"].keys():
        return False
    return all(torch.equal(ours["state"][k][name], theirs["state"][k][name])
               for k in ours["state"] for name in ("step", "exp_avg", "exp_avg_sq"))


@pytest.mark.parametrize("skip", [0, 3])
def test_the_same_bits_as_torch_optim(skip):
    a, b = net(), net()
    ours, theirs = Adam(a.parameters(), lr=1e-3), TorchAdam(b.parameters(), lr=1e-3)
    # the first step of the last layer comes after others when it is skipped at step 0
    steps(a, ours, 40, skip_last_every=skip)
    steps(b, theirs, 40, skip_last_every=skip)
    assert same(a, b)
    assert same_state(ours.state_dict(), theirs.state_dict())


def test_the_comparison_can_fail():
    a, b = net(), net()
    steps(a, Adam(a.parameters(), lr=1e-3), 5)
    steps(b, TorchAdam(b.parameters(), lr=2e-3), 5)
    assert not same(a, b)


def test_a_parameter_without_gradient_is_left_alone():
    model = net()
    before = copy.deepcopy(model)
    opt = Adam(model.parameters(), lr=1e-3)
    steps(model, opt, 1, skip_last_every=1)  # the last layer gets no gradient
    assert torch.equal(model[2].weight, before[2].weight) and not torch.equal(model[0].weight, before[0].weight)
    assert sorted(opt.state_dict()["state"]) == [0, 1]


@pytest.mark.parametrize("direction", ["ours to torch", "torch to ours"])
def test_state_dicts_load_either_way(direction):
    a, b = net(), net()
    first = Adam(a.parameters(), lr=1e-3) if direction == "ours to torch" else TorchAdam(a.parameters(), lr=1e-3)
    steps(a, first, 10)
    b.load_state_dict(a.state_dict())
    second = TorchAdam(b.parameters(), lr=1e-3) if direction == "ours to torch" else Adam(b.parameters(), lr=1e-3)
    second.load_state_dict(copy.deepcopy(first.state_dict()))
    steps(a, first, 10, seed=2)
    steps(b, second, 10, seed=2)
    assert same(a, b)
    assert same_state(*((first.state_dict(), second.state_dict()) if direction == "ours to torch"
                        else (second.state_dict(), first.state_dict())))


def test_a_state_of_other_parameters_is_refused():
    a = net()
    opt = Adam(a.parameters(), lr=1e-3)
    steps(a, opt, 1)
    other = Adam(list(a.parameters())[:2], lr=1e-3)
    with pytest.raises(ValueError, match="cannot load"):
        other.load_state_dict(opt.state_dict())


def test_training_does_not_import_torch_dynamo():
    """torch.optim's optimisers import torch._dynamo when built (seconds of every start)."""
    code = (
        "import sys, numpy as np, torch\n"
        "from hacaudit.agent.learner import Learner\n"
        "from hacaudit.config import LearnerConfig\n"
        "rng = np.random.default_rng(0)\n"
        "lrn = Learner(5, 3, LearnerConfig(batch_size=8), rng)\n"
        "n = 16\n"
        "lrn.buffer.add_batch(rng.normal(size=(n, 5)).astype(np.float32), rng.uniform(-1, 1, (n, 3)).astype(np.float32),"
        " rng.normal(size=n).astype(np.float32), rng.normal(size=(n, 5)).astype(np.float32),"
        " np.full(n, 0.9, np.float32))\n"
        "assert lrn.train(3)['updates'] == 3\n"
        "print('torch._dynamo' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

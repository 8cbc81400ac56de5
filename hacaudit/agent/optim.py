"""Adam for the learners: torch's fused CPU kernel, without ``torch.optim`` around it.

A learner's update is small. On MountainCar's 64-wide networks ``torch.optim.Adam``'s
``step`` and ``zero_grad`` cost about a sixth of it, most of which is Python around the
kernel (the profiler hook, grouping the tensors by device, gathering the state); and
building a ``torch.optim`` optimiser imports ``torch._dynamo``, a few seconds of every
``hacaudit train``'s start. :class:`Adam` calls the kernel ``torch.optim.Adam(fused=True)``
calls, ``torch._fused_adam_``, with the same state and hyper-parameters, so it gives the
same bits (``tests/test_optim.py``), and its ``state_dict`` is ``torch.optim.Adam``'s, so
checkpoints of either load into either. ``python benchmarks/bench_update.py --compare adam``
times the two.
"""

from __future__ import annotations

import torch


class Adam:
    """Adam (no weight decay, no AMSGrad) over a fixed list of CPU float parameters.

    As in ``torch.optim.Adam``, a parameter's state (its step count and the two moving
    averages) is made at its first step with a gradient, and a parameter without a gradient
    is left alone.
    """

    def __init__(self, params, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        self.params: list[torch.Tensor] = list(params)
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        #: per parameter, None until its first step: {"step", "exp_avg", "exp_avg_sq"}
        self.state: list[dict[str, torch.Tensor] | None] = [None] * len(self.params)
        self._lists: tuple[list, list, list] | None = None  # every parameter's state, once all have one

    def zero_grad(self) -> None:
        """Forget the gradients (``torch.optim``'s ``zero_grad(set_to_none=True)``)."""
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        """One Adam step of every parameter that has a gradient."""
        grads = [p.grad for p in self.params]
        if self._lists is not None and None not in grads:
            params, (avgs, sqs, steps) = self.params, self._lists
        else:
            params, avgs, sqs, steps, grads = self._with_grads(grads)
            if not params:
                return
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, grads, avgs, sqs, [], steps, amsgrad=False, lr=self.lr,
                           beta1=self.betas[0], beta2=self.betas[1], weight_decay=0.0, eps=self.eps,
                           maximize=False, grad_scale=None, found_inf=None)

    def _with_grads(self, grads: list) -> tuple[list, list, list, list, list]:
        """The parameters with a gradient and their state (made where missing)."""
        chosen = [i for i, g in enumerate(grads) if g is not None]
        for i in chosen:
            if self.state[i] is None:
                p = self.params[i]
                self.state[i] = {"step": torch.zeros((), dtype=torch.float32, device=p.device),
                                 "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                                 "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
        self._gather()
        picked = [self.state[i] for i in chosen]
        return ([self.params[i] for i in chosen], [s["exp_avg"] for s in picked], [s["exp_avg_sq"] for s in picked],
                [s["step"] for s in picked], [grads[i] for i in chosen])

    def _gather(self) -> None:
        if all(s is not None for s in self.state):
            self._lists = ([s["exp_avg"] for s in self.state], [s["exp_avg_sq"] for s in self.state],
                           [s["step"] for s in self.state])

    def tensors(self) -> list[torch.Tensor]:
        """Every state tensor, in a fixed order (for snapshots)."""
        return [t for s in self.state if s is not None for t in s.values()]

    def state_dict(self) -> dict:
        """The state in ``torch.optim.Adam(fused=True)``'s format."""
        return {
            "state": {i: dict(s) for i, s in enumerate(self.state) if s is not None},
            "param_groups": [{"lr": self.lr, "betas": self.betas, "eps": self.eps, "weight_decay": 0,
                              "amsgrad": False, "maximize": False, "foreach": None, "capturable": False,
                              "differentiable": False, "fused": True, "decoupled_weight_decay": False,
                              "params": list(range(len(self.params)))}],
        }

    def load_state_dict(self, saved: dict) -> None:
        """Load a :meth:`state_dict`, or a ``torch.optim.Adam``'s of the same parameters (its
        hyper-parameters too, as ``torch.optim`` does)."""
        groups = saved["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(self.params):
            raise ValueError(f"an optimiser state of {sum(len(g['params']) for g in groups)} parameters in "
                             f"{len(groups)} group(s) cannot load into {len(self.params)} parameters in one")
        group = groups[0]
        if group.get("amsgrad") or group.get("weight_decay") or group.get("maximize"):
            raise ValueError("only Adam without AMSGrad, weight decay or maximize loads here")
        self.lr, self.eps = float(group["lr"]), float(group["eps"])
        self.betas = (float(group["betas"][0]), float(group["betas"][1]))
        self.state = [None] * len(self.params)
        for slot, key in enumerate(group["params"]):
            s = saved["state"].get(key)
            if s is None:
                continue
            p = self.params[slot]
            self.state[slot] = {
                "step": s["step"].to(dtype=torch.float32, device=p.device).detach().clone().reshape(()),
                "exp_avg": s["exp_avg"].to(dtype=p.dtype, device=p.device).detach().clone(),
                "exp_avg_sq": s["exp_avg_sq"].to(dtype=p.dtype, device=p.device).detach().clone(),
            }
        self._lists = None
        self._gather()


__all__ = ["Adam"]

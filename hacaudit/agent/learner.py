"""TD3, DDPG or SAC on normalised inputs and actions: the learner at each level.

The learner only does arithmetic: it samples its buffer, takes gradient steps
and returns a metrics dict. It knows nothing about goals or logs.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from hacaudit.agent.networks import Actor, Critic, GaussianActor, NumpyActor
from hacaudit.agent.optim import Adam
from hacaudit.agent.plan_terms import GoalGeometry, consistency, lead_shortfall
from hacaudit.config import LearnerConfig
from hacaudit.replay import ReplayBuffer


class Learner:
    """Actor, twin critic, targets and optimisers of one level.

    ``cfg.algo``: "td3" and "ddpg" learn a deterministic actor and explore with
    Gaussian noise on its action; "sac" learns a squashed Gaussian policy with a fixed
    entropy temperature (``cfg.sac_alpha``, as in the paper's code) and explores by
    sampling it.

    ``q_low`` / ``q_high`` clip the bootstrapped target (the bottom level's Q
    lies in [-H, 0] by construction; clipping keeps early estimates sane).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        cfg: LearnerConfig,
        rng: np.random.Generator,
        q_low: float = -np.inf,
        q_high: float = np.inf,
        input_noise: np.ndarray | None = None,
        geometry: GoalGeometry | None = None,
    ):
        self.cfg = cfg
        # The goal map the plan terms need (consistency_weight, lead_weight): top level only.
        self._geometry = geometry
        self._plan_terms = geometry is not None and (cfg.consistency_weight > 0 or cfg.lead_weight > 0)
        # Std per input dim (normalised units) of the smoothness term's noise (smooth_weight).
        self._input_noise = None if input_noise is None else torch.from_numpy(
            np.asarray(input_noise, dtype=np.float32))
        self.action_dim = action_dim
        self.q_low, self.q_high = q_low, q_high
        n_heads = 1 if cfg.algo == "ddpg" else 2
        self.actor = (GaussianActor if cfg.algo == "sac" else Actor)(obs_dim, action_dim, cfg.hidden)
        self.critic = Critic(obs_dim, action_dim, cfg.hidden, n_heads=n_heads)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_opt = Adam(self.actor.parameters(), lr=cfg.lr_actor)
        self.critic_opt = Adam(self.critic.parameters(), lr=cfg.lr_critic)
        self._online = [*self.actor.parameters(), *self.critic.parameters()]
        self._target = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        self.buffer = ReplayBuffer(cfg.buffer_size, obs_dim, action_dim, rng)
        # The teacher's transitions again, for behaviour cloning (LearnerConfig.bc_weight).
        self.demos = ReplayBuffer(cfg.buffer_size, obs_dim, action_dim, rng) if cfg.bc_weight > 0 else None
        self.updates = 0
        self.policy = NumpyActor(self.actor)
        self._torch_gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
        self._saved: list[torch.Tensor] | None = None
        self._saved_updates = 0

    def act(self, x: np.ndarray) -> np.ndarray:
        """Deterministic action for one normalised input."""
        return self.policy(x)

    def explore(self, x: np.ndarray, noise: float, rng: np.random.Generator) -> np.ndarray:
        """An exploring action: SAC samples its policy; TD3 and DDPG add Gaussian noise of
        std ``noise`` to the deterministic action. Either way in [-1, 1]."""
        if self.cfg.algo == "sac":
            return self.policy.sample(x, rng)
        a = self.policy(x)
        return np.clip(a + rng.normal(0.0, noise, size=a.shape), -1.0, 1.0)

    def train(self, n_updates: int) -> dict[str, float]:
        """``n_updates`` gradient steps; returns mean losses and Q statistics."""
        if n_updates <= 0 or len(self.buffer) < self.cfg.batch_size:
            return {}
        cfg = self.cfg
        delay = cfg.policy_delay if cfg.algo == "td3" else 1  # DDPG and SAC: every step
        # The figures of each update, read once at the end: a read per figure per update
        # costs more than the figure on small networks.
        critic_losses, q_means, q_mins, q_maxs, actor_losses = [], [], [], [], []
        for _ in range(n_updates):
            obs, act, rew, nobs, disc = (torch.from_numpy(x) for x in self.buffer.sample(cfg.batch_size))
            with torch.no_grad():
                target = (rew + disc * self._next_value(nobs)).clamp(self.q_low, self.q_high)
            qs = self.critic(obs, act)
            loss = (qs - target).pow(2).mean(dim=1).sum()
            self.critic_opt.zero_grad()
            loss.backward()
            self.critic_opt.step()
            critic_losses.append(loss.detach())
            q0 = qs[0].detach()
            q_means.append(q0.mean())
            q_mins.append(q0.min())
            q_maxs.append(q0.max())
            self.updates += 1
            if self.updates % delay == 0:
                if cfg.algo == "sac":  # maximise min Q - alpha log pi over the policy's own samples
                    pi, logp, pre = self.actor.sample(obs, self._torch_gen)
                    q_pi = self.critic.judge(obs, pi).min(dim=0).values - cfg.sac_alpha * logp
                else:
                    pi, pre = self.actor.forward_preact(obs)
                    q_pi = self.critic.judge(obs, pi)[0]
                cloning = self.demos is not None and len(self.demos) >= cfg.batch_size
                q_size = q_pi.abs().mean().detach().clamp_min(1e-6) if cloning or self._plan_terms else None
                if cloning:  # as in TD3+BC
                    d_obs, d_act = (torch.from_numpy(x) for x in self.demos.sample(cfg.batch_size)[:2])
                    bc = (self.actor(d_obs) - d_act).pow(2).sum(dim=1).mean()
                    a_loss = -q_pi.mean() / q_size + cfg.bc_weight * bc
                else:
                    a_loss = -q_pi.mean()
                if self._plan_terms:  # a weight of 1: a squared threshold costs the Q term's mean size
                    # (with cloning the Q term is already in units of its mean size)
                    a_loss = a_loss + (1.0 if cloning else q_size) * self._plan_loss(obs, act, nobs)
                if cfg.preact_penalty > 0:
                    a_loss = a_loss + cfg.preact_penalty * pre.pow(2).mean()
                if cfg.smooth_weight > 0 and self._input_noise is not None:
                    a_loss = a_loss + cfg.smooth_weight * self._smoothness(obs)
                self.actor_opt.zero_grad()
                a_loss.backward()
                self.actor_opt.step()
                actor_losses.append(a_loss.detach())
                self._soft_update()
        self.policy = NumpyActor(self.actor)
        heads = len(self.critic.weights[0])
        closs, q_sum, aloss = 0.0, 0.0, 0.0
        # summed one by one in update order, as the figures always were (Python 3.12's sum()
        # compensates float rounding, which would change the logged figures' last bits)
        for x in torch.stack(critic_losses).tolist():
            closs += x / heads
        for x in torch.stack(q_means).tolist():
            q_sum += x
        for x in (torch.stack(actor_losses).tolist() if actor_losses else []):
            aloss += x
        return {
            "updates": n_updates,
            "critic_loss": closs / n_updates,
            "actor_loss": aloss / max(len(actor_losses), 1),
            "q_mean": q_sum / n_updates,
            "q_min": min(torch.stack(q_mins).tolist()),
            "q_max": max(torch.stack(q_maxs).tolist()),
        }

    def _plan_loss(self, obs: torch.Tensor, act: torch.Tensor, nobs: torch.Tensor) -> torch.Tensor:
        """The weighted plan terms of :mod:`hacaudit.agent.plan_terms` on this batch."""
        cfg, geo = self.cfg, self._geometry
        loss = obs.new_zeros(())
        if cfg.consistency_weight > 0:
            loss = loss + cfg.consistency_weight * consistency(self.actor, geo, obs, act, nobs)
        if cfg.lead_weight > 0:
            loss = loss + cfg.lead_weight * lead_shortfall(self.actor, geo, obs, nobs, cfg.min_lead,
                                                             cfg.lead_free)
        return loss

    def _smoothness(self, obs: torch.Tensor) -> torch.Tensor:
        """Mean squared change of the deterministic action under input noise (smooth_weight)."""
        noise = torch.randn(obs.shape, generator=self._torch_gen, dtype=obs.dtype) * self._input_noise
        return (self.actor(obs + noise) - self.actor(obs)).pow(2).sum(dim=1).mean()

    def _next_value(self, nobs: torch.Tensor) -> torch.Tensor:
        """The bootstrapped value of the next inputs: min over the target critics of
        TD3's smoothed target action, DDPG's target action, or (SAC) an action of the
        current policy, less alpha times its log-density."""
        cfg = self.cfg
        if cfg.algo == "sac":
            nact, nlogp, _ = self.actor.sample(nobs, self._torch_gen)
            return self.critic_target(nobs, nact).min(dim=0).values - cfg.sac_alpha * nlogp
        nact = self.actor_target(nobs)
        if cfg.algo == "td3" and cfg.target_noise > 0:
            noise = torch.randn(nact.shape, generator=self._torch_gen) * cfg.target_noise
            nact = (nact + noise.clamp(-cfg.target_noise_clip, cfg.target_noise_clip)).clamp(-1, 1)
        return self.critic_target(nobs, nact).min(dim=0).values

    def _all_tensors(self) -> list[torch.Tensor]:
        nets = (self.actor, self.critic, self.actor_target, self.critic_target)
        tensors = [p.detach() for net in nets for p in net.parameters()]
        for opt in (self.actor_opt, self.critic_opt):
            tensors.extend(opt.tensors())
        return tensors

    @torch.no_grad()
    def snapshot(self) -> None:
        """Remember every weight and optimiser tensor, for :meth:`restore` (cheap: one copy)."""
        tensors = self._all_tensors()
        if self._saved is None or len(self._saved) != len(tensors):
            self._saved = [t.clone() for t in tensors]
        else:
            torch._foreach_copy_(self._saved, tensors)
        self._saved_updates = self.updates

    @torch.no_grad()
    def restore(self) -> None:
        """Go back to the last :meth:`snapshot` (after updates that went non-finite)."""
        if self._saved is None:
            raise RuntimeError("restore() before snapshot()")
        torch._foreach_copy_(self._all_tensors(), self._saved)
        self.updates = self._saved_updates
        self.policy = NumpyActor(self.actor)

    @torch.no_grad()
    def _soft_update(self) -> None:
        torch._foreach_lerp_(self._target, self._online, self.cfg.tau)

    def generator_state(self) -> torch.Tensor:
        """State of the target-smoothing noise generator (for an exact resume)."""
        return self._torch_gen.get_state()

    def set_generator_state(self, state: torch.Tensor) -> None:
        self._torch_gen.set_state(state)

    def state_dict(self, training: bool = True) -> dict:
        """Networks (and, for ``training``, targets and optimisers): tensors and plain data only.

        Without ``training`` it is what acting, planning and evaluating need, a quarter
        of the size: checkpoint.pt holds that; resume.pt holds the full state.
        """
        state = {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(), "updates": self.updates}
        if training:
            state.update(
                actor_target=self.actor_target.state_dict(), critic_target=self.critic_target.state_dict(),
                actor_opt=self.actor_opt.state_dict(), critic_opt=self.critic_opt.state_dict(),
            )
        return state

    def load_state_dict(self, state: dict) -> None:
        """Load either kind of :meth:`state_dict`; without targets they start as the online networks."""
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state.get("actor_target", state["actor"]))
        self.critic_target.load_state_dict(state.get("critic_target", state["critic"]))
        if "actor_opt" in state:
            self.actor_opt.load_state_dict(state["actor_opt"])
            self.critic_opt.load_state_dict(state["critic_opt"])
        self.updates = int(state["updates"])
        self.policy = NumpyActor(self.actor)

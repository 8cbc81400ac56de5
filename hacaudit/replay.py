"""Preallocated ring buffers of transitions, sampled with an injected generator."""

from __future__ import annotations

import numpy as np


class ReplayBuffer:
    """A fixed-size ring of transitions ``(obs, action, reward, next_obs, discount)``.

    ``obs`` and ``next_obs`` are the full critic inputs (state, and goal where
    the level has one), already normalised. ``discount`` is the per-transition
    discount (0 where the bootstrap must stop). Memory is allocated once; when
    full, the oldest transitions are overwritten.
    """

    def __init__(self, capacity: int, obs_dim: int, action_dim: int, rng: np.random.Generator):
        if capacity <= 0:
            raise ValueError("capacity must be positive")
        self.capacity = capacity
        self.rng = rng
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.action = np.zeros((capacity, action_dim), dtype=np.float32)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.discount = np.zeros(capacity, dtype=np.float32)
        self.size = 0
        self._next = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward: float, next_obs, discount: float) -> None:
        i = self._next
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.discount[i] = discount
        self._next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def add_batch(self, obs, action, reward, next_obs, discount) -> None:
        """Add ``n`` transitions at once (arrays with a leading dim of ``n``)."""
        n = len(reward)
        if n == 0:
            return
        if n > self.capacity:  # only the newest fit
            obs, action, reward, next_obs, discount = (
                x[-self.capacity :] for x in (obs, action, reward, next_obs, discount)
            )
            n = self.capacity
        idx = (self._next + np.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.action[idx] = action
        self.reward[idx] = reward
        self.next_obs[idx] = next_obs
        self.discount[idx] = discount
        self._next = int((self._next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int) -> tuple[np.ndarray, ...]:
        """``batch_size`` transitions drawn uniformly with replacement."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        idx = self.rng.integers(0, self.size, size=batch_size)
        return self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.discount[idx]

    def state_dict(self) -> dict[str, np.ndarray | int]:
        return {
            "obs": self.obs[: self.size].copy(),
            "action": self.action[: self.size].copy(),
            "reward": self.reward[: self.size].copy(),
            "next_obs": self.next_obs[: self.size].copy(),
            "discount": self.discount[: self.size].copy(),
            "next": self._next,
        }

    def load_state_dict(self, state: dict) -> None:
        """Put back what :meth:`state_dict` returned (arrays may be numpy arrays or tensors)."""
        n = len(state["reward"])
        if n > self.capacity:
            raise ValueError(f"{n} stored transitions do not fit a buffer of {self.capacity}")
        for name in ("obs", "action", "reward", "next_obs", "discount"):
            values = np.asarray(state[name], dtype=np.float32)
            target = getattr(self, name)
            if values.shape[1:] != target.shape[1:]:
                raise ValueError(f"buffer field {name!r} has shape {values.shape[1:]}, expected {target.shape[1:]}")
            target[:n] = values
        self.size = n
        self._next = int(state["next"]) % self.capacity

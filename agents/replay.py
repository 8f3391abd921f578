"""The replay buffer (Lin, 1992; paper §6.2: capacity 50,000): preallocated arrays, a ring."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from agents.her import EpisodeTable


def to_tensors(arrays: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    """A batch of numpy arrays as tensors on ``device`` (no copy on the CPU)."""
    return {k: torch.from_numpy(v).to(device) for k, v in arrays.items()}


def ring_order(size: int, ptr: int, capacity: int) -> np.ndarray:
    """The rows of a ring buffer of ``capacity`` holding ``size`` rows, oldest first: in place until it
    is full, then starting at the write pointer ``ptr``."""
    return np.arange(size) if size < capacity else (ptr + np.arange(size)) % capacity


class ReplayBuffer:
    """Transitions ``(s, a, s', g, achieved goal of s', terminal)`` in preallocated float32 arrays.

    ``terminal`` is True only when ``s'`` reaches ``g``; a time-limit truncation is stored as a
    non-terminal transition. ``episode`` and ``step`` record where each transition came from.
    """

    FIELDS = ("state", "action", "next_state", "goal", "next_achieved")

    @staticmethod
    def nbytes(capacity: int, state_dim: int, action_dim: int, goal_dim: int) -> int:
        """Bytes of the preallocated arrays of a buffer of ``capacity`` rows."""
        return int(capacity) * (4 * (2 * state_dim + action_dim + 2 * goal_dim) + 1 + 8 + 8)

    def __init__(self, capacity: int, state_dim: int, action_dim: int, goal_dim: int,
                 track_episodes: bool = False):
        self.capacity = int(capacity)
        dims = {"state": state_dim, "action": action_dim, "next_state": state_dim, "goal": goal_dim,
                "next_achieved": goal_dim}
        self.data = {k: np.zeros((self.capacity, d), dtype=np.float32) for k, d in dims.items()}
        self.terminal = np.zeros(self.capacity, dtype=bool)
        self.episode = np.zeros(self.capacity, dtype=np.int64)
        self.step = np.zeros(self.capacity, dtype=np.int64)
        self.ptr = 0
        self.size = 0
        # per-episode indices, for hindsight relabelling (agents.her)
        self.episodes = EpisodeTable(self.capacity) if track_episodes else None

    def __len__(self) -> int:
        return self.size

    def add(self, state, action, next_state, goal, next_achieved, terminal, episode, step) -> None:
        """Add a batch of ``n`` transitions (leading dimension n)."""
        n = len(terminal)
        idx = (self.ptr + np.arange(n)) % self.capacity
        if self.episodes is not None:
            eps = np.broadcast_to(np.asarray(episode, dtype=np.int64), (n,))
            steps = np.broadcast_to(np.asarray(step, dtype=np.int64), (n,))
            held = (idx < self.size) | (self.size == self.capacity)
            self.episodes.record(idx, eps, steps, np.where(held, self.episode[idx], -1))
        for k, v in zip(self.FIELDS, (state, action, next_state, goal, next_achieved), strict=True):
            self.data[k][idx] = v
        self.terminal[idx] = terminal
        self.episode[idx] = episode
        self.step[idx] = step
        self.ptr = int((self.ptr + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator,
               device: torch.device) -> dict[str, torch.Tensor]:
        return self.batch(rng.integers(0, self.size, size=batch_size), device)

    def batch(self, idx: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
        return to_tensors(self.arrays(idx), device)

    def arrays(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """The rows ``idx`` of every field and ``terminal`` (fresh copies)."""
        return {**{k: self.data[k][idx] for k in self.FIELDS}, "terminal": self.terminal[idx]}

    def state_dict(self) -> dict[str, Any]:
        return {"ptr": self.ptr, "size": self.size, "terminal": self.terminal[: self.size].copy(),
                "episode": self.episode[: self.size].copy(), "step": self.step[: self.size].copy(),
                **{k: v[: self.size].copy() for k, v in self.data.items()}}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        n = int(d["size"])
        self.size, self.ptr = n, int(d["ptr"])
        for k in self.data:
            self.data[k][:n] = d[k]
        self.terminal[:n], self.episode[:n], self.step[:n] = d["terminal"], d["episode"], d["step"]
        if self.episodes is not None:  # rebuild in insertion order, ``stride`` rows at a time
            self.episodes = EpisodeTable(self.capacity)
            stride = self.stride_of_layout()
            order = ring_order(n, self.ptr, self.capacity)
            self.episodes.stride = stride or 1
            for start in range(0, n, self.episodes.stride):
                rows = order[start:start + self.episodes.stride]
                self.episodes.record(rows, self.episode[rows], self.step[rows], None, any_size=True)
            self.episodes.stride = stride  # 0: no episode has two steps yet; the next add sets it

    def stride_of_layout(self) -> int:
        """Rows between consecutive steps of an episode (the adds' size), read from the stored
        episodes and steps; 0 if no episode has two stored steps."""
        n = self.size
        order = np.lexsort((self.step[:n], self.episode[:n]))
        e, t = self.episode[:n][order], self.step[:n][order]
        pair = np.flatnonzero((e[1:] == e[:-1]) & (t[1:] == t[:-1] + 1))
        if not len(pair):
            return 0
        return int((order[pair[0] + 1] - order[pair[0]]) % self.capacity)

"""Hindsight experience replay (Andrychowicz et al., 2017) at sampling time, for every agent.

A fraction ``k / (k + 1)`` of each batch gets its goal replaced by a goal the agent achieved in the
same episode (``k = 4`` by default):

* ``future`` — the achieved goal of ``s'`` of a transition at the same or a later step;
* ``final`` — that of the episode's last stored transition;
* ``episode`` — that of any transition of the episode.

The relabelled transition's success (its ``terminal`` flag, and so its reward) is recomputed with the
adapter's success test, which is the env's vectorised ``compute_reward``. For COE-DDPG a relabelled
goal ``g'`` enters the compositional target like any goal — ``m = G_t(s, a, g')`` and
``y = Q_t(s, a, m)·Q_t(m, μ_t(m, g'), g')``, or ``γ`` when ``s'`` reaches ``g'`` — and the Generator is
trained on it too; the grounding update ``Q(s, a, achieved goal of s') → γ`` does not use the goal,
so relabelling leaves it as it is.

Episodes run side by side, so their transitions interleave in the ring buffer; :class:`EpisodeIndex`
keeps, for every episode, the buffer indices of its stored transitions in step order.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

STRATEGIES = ("none", "future", "final", "episode")


class EpisodeIndex:
    """Buffer indices of each episode's transitions, oldest first, kept in step with ring overwrites
    (the ring overwrites in insertion order, so an episode always loses its oldest transition first)."""

    def __init__(self) -> None:
        self.indices: dict[int, deque[int]] = {}

    def overwrite(self, episode: int) -> None:
        """The oldest stored transition of ``episode`` has been overwritten."""
        q = self.indices[episode]
        q.popleft()
        if not q:
            del self.indices[episode]

    def add(self, episode: int, index: int) -> None:
        self.indices.setdefault(episode, deque()).append(index)

    def pick(self, episode: int, index: int, steps: np.ndarray, strategy: str,
             rng: np.random.Generator) -> int:
        """A buffer index whose achieved goal relabels the transition at ``index``."""
        q = self.indices[episode]
        if strategy == "final":
            return q[-1]
        if strategy == "episode":
            return q[int(rng.integers(len(q)))]
        # future: this transition or a later one. An episode's stored steps are consecutive (it loses
        # only its oldest ones), so this transition sits at position step - first step.
        pos = int(steps[index] - steps[q[0]])
        return q[pos + int(rng.integers(len(q) - pos))]


def relabel(batch_idx: np.ndarray, buffer, index: EpisodeIndex, strategy: str, k: int,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """For each sampled buffer index, the index whose achieved goal becomes its goal (``-1``: keep the
    original goal), and the mask of relabelled rows."""
    n = len(batch_idx)
    chosen = np.full(n, -1, dtype=np.int64)
    if strategy == "none" or k == 0:
        return chosen, chosen >= 0
    rows = np.flatnonzero(rng.random(n) < k / (k + 1))
    for r in rows:
        i = int(batch_idx[r])
        chosen[r] = index.pick(int(buffer.episode[i]), i, buffer.step, strategy, rng)
    return chosen, chosen >= 0


def in_sample_subgoals(batch_idx: np.ndarray, chosen: np.ndarray, buffer, index: EpisodeIndex,
                       rng: np.random.Generator) -> np.ndarray:
    """In-sample subgoals (Transitive RL, Park et al. 2026) for relabelled rows: the transition at
    buffer index ``i`` (episode step t) whose goal is the achieved goal of index ``j`` (step u > t) of
    the same episode gets a buffer index ``k`` of that episode with step uniform in ``t … u − 1``; its
    achieved goal ``m`` lies on a path the agent actually took from ``s`` to the goal, so
    ``Q(s, a, m)·V(s'_k, g)`` composes two values of that path. ``-1`` for rows with none: goal not
    relabelled, or relabelled to its own next state (u = t, a terminal row) or to an earlier step."""
    out = np.full(len(batch_idx), -1, dtype=np.int64)
    steps = buffer.step
    for r in np.flatnonzero(chosen >= 0):
        i, j = int(batch_idx[r]), int(chosen[r])
        span = int(steps[j] - steps[i])
        if span > 0:
            q = index.indices[int(buffer.episode[i])]
            out[r] = q[int(steps[i] - steps[q[0]]) + int(rng.integers(span))]
    return out


def following(indices: np.ndarray, buffer, index: EpisodeIndex) -> np.ndarray:
    """The buffer index of the transition one step after each of ``indices`` in its episode, whose
    action is the one the episode took from that transition's ``s'`` (``second_factor=stored``);
    ``-1`` where there is none (the episode's last stored step, or an index of ``-1``)."""
    out = np.full(len(indices), -1, dtype=np.int64)
    steps = buffer.step
    for r in np.flatnonzero(indices >= 0):
        i = int(indices[r])
        q = index.indices[int(buffer.episode[i])]
        pos = int(steps[i] - steps[q[0]]) + 1
        if pos < len(q):
            out[r] = q[pos]
    return out


def apply_relabel(batch: dict[str, torch.Tensor], buffer, chosen: np.ndarray, mask: np.ndarray,
                  success) -> dict[str, torch.Tensor]:
    """Replace goals of the masked rows by ``next_achieved[chosen]`` and recompute ``terminal``."""
    if not mask.any():
        return batch
    goal = batch["goal"].cpu().numpy().copy()
    goal[mask] = buffer.data["next_achieved"][chosen[mask]]
    terminal = batch["terminal"].cpu().numpy().copy()
    terminal[mask] = success(batch["next_achieved"].cpu().numpy()[mask], goal[mask])
    dev = batch["goal"].device
    return {**batch, "goal": torch.from_numpy(goal).to(dev), "terminal": torch.from_numpy(terminal).to(dev)}

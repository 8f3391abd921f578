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

Episodes run side by side, so their transitions interleave in the ring buffer. Every add holds one
transition per env slot, in slot order, and an episode stays in its slot, so an episode's consecutive
steps lie ``stride`` rows apart (the add's size, modulo the capacity): :class:`EpisodeTable` keeps per
episode its first stored row and step and how many it has, and every pick below is array arithmetic
on them, with no Python loop over the batch. The draws are those of a loop that calls
``rng.integers(m)`` row by row (``Generator.integers`` with an array of bounds draws the same stream),
so the batches are bit for bit those of the per-row code this replaced (``tests/test_her.py``).
"""

from __future__ import annotations

import numpy as np

STRATEGIES = ("none", "future", "final", "episode")


class EpisodeTable:
    """Per episode id (a dense integer): the ring row and episode step of its oldest stored transition
    and how many it has stored; the ring's ``stride`` (transitions per add) and ``capacity``."""

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self.stride = 0
        self.first_row = np.zeros(0, dtype=np.int64)
        self.first_step = np.zeros(0, dtype=np.int64)
        self.count = np.zeros(0, dtype=np.int64)

    def _grow(self, top: int) -> None:
        if top < len(self.count):
            return
        n = max(top + 1, 2 * len(self.count), 64)
        for name in ("first_row", "first_step", "count"):
            old = getattr(self, name)
            new = np.zeros(n, dtype=np.int64)
            new[: len(old)] = old
            setattr(self, name, new)

    def record(self, rows: np.ndarray, episodes: np.ndarray, steps: np.ndarray,
               overwritten: np.ndarray | None, any_size: bool = False) -> None:
        """Rows ``rows`` (one add, in slot order) now hold step ``steps`` of ``episodes``; where
        ``overwritten`` (the episode ids the rows held, or -1) is set, that episode lost its oldest
        stored transition. A ``ValueError`` if the add breaks the layout the picks rely on
        (``any_size``: a rebuild from stored rows, whose chunks need not be whole adds)."""
        n = len(rows)
        if self.stride == 0:
            self.stride = n
        elif n != self.stride and not any_size:
            raise ValueError(f"hindsight relabelling needs every add to hold one transition per env slot: "
                             f"{n} after {self.stride}")
        if episodes.min() < 0:
            raise ValueError(f"episode ids must be >= 0, got {int(episodes.min())}")
        self._grow(int(episodes.max()))
        if overwritten is not None:
            old = overwritten[overwritten >= 0]
            if len(old):
                if len(np.unique(old)) != len(old) or np.any(self.first_row[old] != rows[overwritten >= 0]):
                    raise ValueError("the ring overwrote a transition that is not its episode's oldest")
                self.first_row[old] = (self.first_row[old] + self.stride) % self.capacity
                self.first_step[old] += 1
                self.count[old] -= 1
        fresh = self.count[episodes] == 0
        self.first_row[episodes[fresh]] = rows[fresh]
        self.first_step[episodes[fresh]] = steps[fresh]
        go_on = ~fresh
        e = episodes[go_on]
        if np.any(self.row_at_step(e, self.first_step[e] + self.count[e]) != rows[go_on]) or \
                np.any(self.first_step[e] + self.count[e] != steps[go_on]):
            raise ValueError("an episode must go on in its own slot, one step at a time")
        self.count[episodes] += 1

    def row_at_step(self, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """The ring row of step ``steps`` of ``episodes`` (stored or, one past the last, the next)."""
        return (self.first_row[episodes] + self.stride * (steps - self.first_step[episodes])) % self.capacity

    def last_step(self, episodes: np.ndarray) -> np.ndarray:
        return self.first_step[episodes] + self.count[episodes] - 1

    def rows(self, episode: int) -> list[int]:
        """The stored rows of ``episode``, oldest first (for tests and audits)."""
        e = np.full(int(self.count[episode]), episode)
        return self.row_at_step(e, self.first_step[episode] + np.arange(len(e))).tolist()

    def episode_ids(self) -> np.ndarray:
        return np.flatnonzero(self.count > 0)


def relabel(batch_idx: np.ndarray, buffer, table: EpisodeTable, strategy: str, k: int,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """For each sampled buffer index, the index whose achieved goal becomes its goal (``-1``: keep the
    original goal), and the mask of relabelled rows."""
    n = len(batch_idx)
    chosen = np.full(n, -1, dtype=np.int64)
    if strategy == "none" or k == 0:
        return chosen, chosen >= 0
    rows = np.flatnonzero(rng.random(n) < k / (k + 1))
    i = batch_idx[rows]
    if strategy == "future":
        chosen[rows] = future_rows(i, buffer, table, rng)
    else:
        e = buffer.episode[i]
        u = table.last_step(e) if strategy == "final" else table.first_step[e] + rng.integers(table.count[e])
        chosen[rows] = table.row_at_step(e, u)
    return chosen, chosen >= 0


def future_rows(indices: np.ndarray, buffer, table: EpisodeTable, rng: np.random.Generator) -> np.ndarray:
    """HER's ``future`` pick: for each buffer index, the row of a uniform stored step of its episode at
    the same step or a later one (whose ``next_achieved`` becomes the goal)."""
    e, t = buffer.episode[indices], buffer.step[indices]
    return table.row_at_step(e, t + rng.integers(table.last_step(e) - t + 1))


def in_sample_subgoals(batch_idx: np.ndarray, chosen: np.ndarray, buffer, table: EpisodeTable,
                       rng: np.random.Generator) -> np.ndarray:
    """In-sample subgoals (Transitive RL, Park et al. 2026) for relabelled rows: the transition at
    buffer index ``i`` (episode step t) whose goal is the achieved goal of index ``j`` (step u > t) of
    the same episode gets a buffer index ``k`` of that episode with step uniform in ``t … u − 1``; its
    achieved goal ``m`` lies on a path the agent actually took from ``s`` to the goal, so
    ``Q(s, a, m)·V(s'_k, g)`` composes two values of that path. ``-1`` for rows with none: goal not
    relabelled, or relabelled to its own next state (u = t, a terminal row) or to an earlier step."""
    out = np.full(len(batch_idx), -1, dtype=np.int64)
    rows = np.flatnonzero(chosen >= 0)
    i = batch_idx[rows]
    span = buffer.step[chosen[rows]] - buffer.step[i]
    rows, i, span = rows[span > 0], i[span > 0], span[span > 0]
    out[rows] = table.row_at_step(buffer.episode[i], buffer.step[i] + rng.integers(span))
    return out


def following(indices: np.ndarray, buffer, table: EpisodeTable) -> np.ndarray:
    """The buffer index of the transition one step after each of ``indices`` in its episode, whose
    action is the one the episode took from that transition's ``s'`` (``second_factor=stored``);
    ``-1`` where there is none (the episode's last stored step, or an index of ``-1``)."""
    out = np.full(len(indices), -1, dtype=np.int64)
    rows = np.flatnonzero(indices >= 0)
    i = indices[rows]
    e, t = buffer.episode[i], buffer.step[i]
    on = t < table.last_step(e)
    out[rows[on]] = table.row_at_step(e[on], t[on] + 1)
    return out


def apply_relabel(batch: dict[str, np.ndarray], buffer, chosen: np.ndarray, mask: np.ndarray,
                  success) -> dict[str, np.ndarray]:
    """Replace goals of the masked rows of the numpy ``batch`` (in place; it holds fresh copies) by
    ``next_achieved[chosen]`` and recompute ``terminal``."""
    if mask.any():
        batch["goal"][mask] = buffer.data["next_achieved"][chosen[mask]]
        batch["terminal"][mask] = success(batch["next_achieved"][mask], batch["goal"][mask])
    return batch

"""The batches an update trains on, built from what the agent declares it needs.

An agent says which parts its batches hold with :attr:`batch_parts` (a class attribute or a property
reading its config); the trainer passes them to :func:`sample` and never looks at the agent's name.
The parts, each a set of extra keys on top of the uniform rows (``state``, ``action``,
``next_state``, ``goal``, ``next_achieved``, ``terminal``):

========================  ===============================================================================
``subgoals``              in-sample subgoals (Transitive RL) between a row and its relabelled goal
                          (:func:`agents.her.in_sample_subgoals`): ``subgoal``, ``subgoal_state``,
                          ``has_subgoal``; needs ``her`` ≠ ``none``
``subgoal_action``        with ``subgoals``: the action the episode took next from the subgoal's state
``offsets``               with ``subgoals``: ``subgoal_steps`` (steps from ``s`` to the subgoal's state,
                          ≥ 1) and ``goal_steps`` (steps from ``s`` to the relabelled goal)
``future``                a later state of the same episode, drawn with probability ∝ ``γ^Δ`` over the
                          stored steps Δ ≥ 0 after the row (Contrastive RL's positives; QRL's future
                          goals): ``future_state``, ``future_goal``
========================  ===============================================================================

HER's relabelling (``her``, ``her_k``) is the config's and applies to every agent's batches. The draws
for the rows and the relabelling come first, in the order the trainer made them before this module
existed, so the batches of every agent that asks for no new part are bit for bit the earlier ones.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.her import apply_relabel, following, in_sample_subgoals, relabel
from agents.replay import to_tensors
from coe_base.errors import ConfigError

#: every part reads the buffer's per-episode index (:func:`needs_episodes`)
PARTS = ("subgoals", "subgoal_action", "offsets", "future")


def parts_of(agent) -> tuple[str, ...]:
    """The parts ``agent`` declares (``batch_parts``; none by default), checked against :data:`PARTS`."""
    parts = tuple(getattr(agent, "batch_parts", ()) or ())
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        raise ConfigError(f"{type(agent).__name__}.batch_parts has unknown part(s) {unknown}; "
                         f"parts: {', '.join(PARTS)}")
    if ("subgoal_action" in parts or "offsets" in parts) and "subgoals" not in parts:
        raise ConfigError(f"{type(agent).__name__}.batch_parts: subgoal_action and offsets come with "
                          f"subgoals")
    return parts


def needs_episodes(parts: tuple[str, ...], her: str) -> bool:
    """Whether the buffer must keep its per-episode index (:class:`agents.her.EpisodeTable`)."""
    return her != "none" or bool(parts)


def future_rows_geometric(indices: np.ndarray, buffer, table, gamma: float,
                          rng: np.random.Generator) -> np.ndarray:
    """For each buffer index (episode step t), the row of a stored step ``t + Δ`` of its episode with
    ``P(Δ) ∝ γ^Δ`` for Δ in ``0 … last − t`` (a geometric law cut at the episode's last stored step,
    by its inverse CDF: one uniform draw per row)."""
    e, t = buffer.episode[indices], buffer.step[indices]
    n = table.last_step(e) - t + 1
    u = rng.random(len(indices))
    delta = np.floor(np.log1p(-u * (1.0 - gamma ** n)) / np.log(gamma)).astype(np.int64)
    return table.row_at_step(e, t + np.clip(delta, 0, n - 1))


def sample(buffer, parts: tuple[str, ...], batch_size: int, her: str, her_k: int, gamma: float,
           rng: np.random.Generator, success, device: torch.device) -> dict[str, torch.Tensor]:
    """One batch: uniform rows, HER's relabelled goals, then the declared ``parts`` (numpy, then
    tensors once). ``success(achieved, desired)``: the task's test, for relabelled rows' ``terminal``."""
    if her == "none" and not parts:
        return buffer.sample(batch_size, rng, device)
    table = buffer.episodes
    idx = rng.integers(0, len(buffer), size=batch_size)
    chosen, mask = relabel(idx, buffer, table, her, her_k, rng)
    batch = apply_relabel(buffer.arrays(idx), buffer, chosen, mask, success)
    data = buffer.data
    if "subgoals" in parts:
        k = in_sample_subgoals(idx, chosen, buffer, table, rng)
        has = k >= 0
        kk = np.where(has, k, idx)
        batch["subgoal"] = data["next_achieved"][kk]
        batch["subgoal_state"] = data["next_state"][kk]
        batch["has_subgoal"] = has & ~batch["terminal"]
        if "subgoal_action" in parts:  # the action the episode took from s'_k
            nxt = following(k, buffer, table)
            batch["subgoal_action"] = data["action"][np.where(nxt >= 0, nxt, idx)]
        if "offsets" in parts:
            step = buffer.step
            batch["subgoal_steps"] = (step[kk] - step[idx] + 1).astype(np.float32)
            goal_row = np.where(chosen >= 0, chosen, idx)
            batch["goal_steps"] = (step[goal_row] - step[idx] + 1).astype(np.float32)
    if "future" in parts:
        f = future_rows_geometric(idx, buffer, table, gamma, rng)
        batch["future_state"] = data["next_state"][f]
        batch["future_goal"] = data["next_achieved"][f]
    return to_tensors(batch, device)

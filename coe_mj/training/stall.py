"""Data collected from stall states: random actions where a collecting episode's ball is pinned.

Issue #24's policy audit (:mod:`coe_mj.experiments.audit_policy`) finds that most failing episodes in
PointMaze_Large end *stalled*: the ball moved less than a tenth of a cell over its last 50 steps,
pushed into a wall far from the goal, where no critic knows the way out. HER's ε-random actions
everywhere did not free the pins. This is the audit's other suggestion, aimed at the pins alone: while
collecting, an episode whose achieved goal has stayed within ``stall_distance`` cells of each of its
last ``stall_window`` positions (the audit's own stall test) takes its next ``stall_escape_steps``
actions at random, so the replay buffer holds ways out of the states the policy gets stuck in.

``stall_escape_action`` says which random actions: ``held``, one action drawn uniformly from the
action box when the stall is seen and held for the escape (a random heading), ``uniform``, a fresh
draw every step, or ``across``, for 2-D actions, the policy's own action at the stall turned a
quarter turn either way (the side drawn at random) and scaled to the edge of the box, held: a pinned
ball is pushed at full force into a wall, and the push turned slides it along the wall. From rest
in PointMaze_Large a fresh draw every step moves the ball 0.10 cells in 20 steps and 0.32 in 50 (a
random walk of forces), a held draw 0.35 cells in 20 steps and 0.75 in 30 (20 episodes each,
measured when this was written): ``held`` is the default. Off by default
(``stall_escape_steps = 0``); not in the paper.

:func:`escaping_policy` puts the same escapes on any policy at act time, for evaluation
(``coe-mj evaluate --stall-escape-steps``): the policy acts as it is until
its ball stalls, then takes the escape, then acts again. It changes no training.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

ESCAPE_ACTIONS = ("held", "uniform", "across")


class StallEscape:
    """Per collecting episode: its last ``window`` achieved goals, the escape steps it has left and,
    for ``held`` escapes, the action it holds."""

    def __init__(self, n: int, goal_dim: int, action_dim: int, window: int, distance: float, steps: int,
                 kind: str = "held"):
        # kind: one of ESCAPE_ACTIONS (Experimental.validate checks stall_escape_action)
        self.window, self.distance, self.steps, self.kind = window, distance, steps, kind
        self.ring = np.zeros((window, n, goal_dim))
        self.seen = np.zeros(n, dtype=np.int64)  # positions recorded since the episode began
        self.left = np.zeros(n, dtype=np.int64)  # escape actions still to take
        self.held = np.zeros((n, action_dim))  # the held escape actions (kind "held")
        self.begun = np.zeros(n, dtype=np.int64)  # escapes begun per slot, ever (restart keeps it)

    def escaping(self, achieved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Record this step's achieved goals ``[n, goal_dim]``; the masks of the episodes that take a
        random action this step (a stall just seen, or an escape under way) and of those whose stall
        was seen this step (an escape begins)."""
        n = len(self.seen)
        full = self.seen >= self.window
        moved = np.linalg.norm(self.ring - achieved, axis=-1).max(axis=0)  # over the window
        stalled = full & (moved < self.distance) & (self.left == 0)
        self.left[stalled] = self.steps
        self.begun += stalled
        self.ring[self.seen % self.window, np.arange(n)] = achieved
        self.seen += 1
        escape = self.left > 0
        self.left[escape] -= 1
        return escape, stalled

    def act(self, achieved: np.ndarray, action: np.ndarray, low: np.ndarray, high: np.ndarray,
            rng: np.random.Generator) -> int:
        """Replace, in place, the ``action`` rows of the escaping episodes (see :meth:`escaping`) by
        random ones in ``[low, high]``; returns how many were replaced."""
        escape, begun = self.escaping(achieved)
        if self.kind == "uniform":
            action[escape] = rng.uniform(low, high, size=(int(escape.sum()), action.shape[-1]))
        elif self.kind == "across":
            self.held[begun] = across(action[begun], low, high, rng)
            action[escape] = self.held[escape]
        else:
            self.held[begun] = rng.uniform(low, high, size=(int(begun.sum()), action.shape[-1]))
            action[escape] = self.held[escape]
        return int(escape.sum())

    def restart(self, done: np.ndarray) -> None:
        """Episodes ``done`` start afresh: no history, no escape under way."""
        self.seen[done] = 0
        self.left[done] = 0


def across(push: np.ndarray, low: np.ndarray, high: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``push`` (rows of 2-D actions) turned a quarter turn, each row's side drawn at random, and
    scaled from the box's centre to its edge; a row with no push gets a uniform draw instead."""
    if push.shape[-1] != 2:
        raise ValueError(f"across escapes turn 2-D actions, got {push.shape[-1]}-D ones")
    centre, half = (high + low) / 2, (high - low) / 2
    x = (push - centre) / half
    turned = x[:, ::-1] * np.array([-1.0, 1.0]) * rng.choice([-1.0, 1.0], size=(len(x), 1))
    size = np.abs(turned).max(axis=-1, keepdims=True)
    out = centre + half * turned / np.maximum(size, 1e-12)
    still = size[:, 0] < 1e-6
    out[still] = rng.uniform(low, high, size=(int(still.sum()), 2))
    return out


def escaping_policy(act: Callable[[np.ndarray, np.ndarray], np.ndarray], adapter, n: int, steps: int,
                    rng: np.random.Generator, window: int = 50, distance: float = 0.1,
                    kind: str = "held") -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``act(states, goals)`` over ``n`` episodes run side by side, with a :class:`StallEscape` on top:
    a slot whose achieved goal has stayed within ``distance`` cells of each of its last ``window``
    positions takes its next ``steps`` actions at random (``kind``), drawn from ``rng``. Stateful: one
    wrapper per batch of first episodes (the fixed evaluation set), as :func:`run_fixed_set
    <coe_mj.training.trainer.run_fixed_set>` runs them; the defaults are the collection switches'
    (``stall_window``, ``stall_distance``, ``stall_escape_action``). The wrapper's ``escapes_begun``
    counts, per slot, the escapes it has begun."""
    if steps < 1 or window < 1 or not distance > 0 or kind not in ESCAPE_ACTIONS:
        raise ValueError(f"escapes need steps >= 1, window >= 1, distance > 0 and kind in {ESCAPE_ACTIONS}, "
                         f"got {steps}, {window}, {distance}, {kind!r}")
    stall = StallEscape(n, adapter.goal_dim, adapter.action_dim, window, distance * adapter.cell_size, steps,
                        kind)

    def escaping(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        action = np.array(act(states, goals), dtype=np.float64)
        stall.act(adapter.state_to_goal(states), action, adapter.action_low, adapter.action_high, rng)
        return action

    escaping.escapes_begun = stall.begun  # type: ignore[attr-defined]  # updated in place
    return escaping

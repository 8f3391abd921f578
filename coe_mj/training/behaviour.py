"""The policy that collects the data: the agent's exploring policy, wrapped by the research rules that
are switched on (like SB3's action noise and callbacks). None is the paper's; each is off by default.

* :class:`PlannerGoals` (``planner=landmarks`` with ``planner_collect``): the actor pursues the landmark
  planner's next waypoint instead of the goal (:mod:`agents.planner`);
* :class:`RandomActions` (``random_action_prob``): HER's ε-random actions (Andrychowicz et al. 2017);
* :class:`StallEscapes` (``stall_escape_steps``): random actions where a ball has stalled
  (:mod:`coe_mj.training.stall`).

:func:`behaviour` builds the wrapped policy for one collection; the trainer's loop calls it, tells it
which episodes ended and reads its statistics, and knows none of the rules. The random draws are the
ones the loop made when the rules were written into it (the agent's noise, then the ε-swap, then the
escapes, all from the run's generator), so a run trains bit for bit as before (tests/golden.json).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from coe_mj.training.stall import StallEscape


class ActionRule:
    """A rule on the collecting actions: it may replace rows of ``action`` in place."""

    def __call__(self, obs: Any, action: np.ndarray, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def restart(self, done: np.ndarray) -> None:
        """Episodes ``done`` ended; their slots start afresh."""

    def stats(self, n_steps: int) -> dict[str, float]:
        """What the rule did over the collection's ``n_steps`` env steps (metrics.jsonl)."""
        return {}


class RandomActions(ActionRule):
    """With probability ``prob`` per episode and step, an action drawn uniformly from the action box."""

    def __init__(self, adapter, prob: float):
        self.adapter, self.prob = adapter, prob

    def __call__(self, obs, action, rng):
        swap = rng.random(len(action)) < self.prob
        action[swap] = rng.uniform(self.adapter.action_low, self.adapter.action_high,
                                   size=(int(swap.sum()), action.shape[-1]))


class StallEscapes(ActionRule):
    """:class:`~coe_mj.training.stall.StallEscape` over the collecting episodes; its statistic is the
    fraction of the collected actions that were escapes (``stall_escape_fraction``)."""

    def __init__(self, adapter, cfg, n: int):
        self.adapter, self.escapes = adapter, 0
        x = cfg.experimental
        self.stall = StallEscape(n, adapter.goal_dim, adapter.action_dim, x.stall_window,
                                 x.stall_distance * adapter.cell_size, x.stall_escape_steps,
                                 x.stall_escape_action)

    def __call__(self, obs, action, rng):
        a = self.adapter
        self.escapes += self.stall.act(a.achieved(obs), action, a.action_low, a.action_high, rng)

    def restart(self, done):
        self.stall.restart(done)

    def stats(self, n_steps):
        return {"stall_escape_fraction": self.escapes / n_steps}


class PlannerGoals:
    """The goal the actor pursues: the landmark planner's next waypoint toward ``g``, its landmarks
    refreshed from the buffer every ``planner_refresh`` env steps (``refresh(env_steps)``)."""

    def __init__(self, planner, every: int, n: int, env_steps: Callable[[], int],
                 refresh: Callable[[int], None]):
        self.planner, self.every, self.n, self.env_steps, self.refresh = planner, every, n, env_steps, refresh

    def __call__(self, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        steps = self.env_steps()
        if not self.planner.ready or steps % self.every < self.n:
            self.refresh(steps)
        return self.planner.waypoints(s, g)[0]


class Behaviour:
    """``act(s, g)`` of the agent's exploring policy, toward ``goals(s, g)`` (the goal itself unless a
    planner is collecting), then each rule of ``rules`` on the action, in order."""

    def __init__(self, act: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 goals: Callable[[np.ndarray, np.ndarray], np.ndarray] | None, rules: list[ActionRule],
                 rng: np.random.Generator):
        self.act, self.goals, self.rules, self.rng = act, goals, rules, rng

    def __call__(self, obs: Any, s: np.ndarray, g: np.ndarray) -> np.ndarray:
        action = self.act(s, g if self.goals is None else self.goals(s, g))
        for rule in self.rules:
            rule(obs, action, self.rng)
        return action

    def restart(self, done: np.ndarray) -> None:
        for rule in self.rules:
            rule.restart(done)

    def stats(self, n_steps: int) -> dict[str, float]:
        return {k: v for rule in self.rules for k, v in rule.stats(n_steps).items()}


def behaviour(trainer, n: int, learn: bool) -> Behaviour:
    """The collecting policy of ``trainer``'s config over ``n`` episodes side by side: the agent's action
    with its exploration noise, and the rules that are switched on (the planner's goals only while
    learning)."""
    cfg, a, agent, rng = trainer.cfg, trainer.adapter, trainer.agent, trainer.rng
    goals = None
    if trainer.planner is not None and cfg.planning.planner_collect and learn:
        goals = PlannerGoals(trainer.planner, cfg.planning.planner_refresh, n,
                             lambda: trainer.state.env_steps, trainer.refresh_planner)
    rules: list[ActionRule] = []
    if cfg.explore.random_action_prob > 0:
        rules.append(RandomActions(a, cfg.explore.random_action_prob))
    if cfg.experimental.stall_escape_steps:
        rules.append(StallEscapes(a, cfg, n))
    return Behaviour(lambda s, g: agent.act(s, g, cfg.explore.exploration_noise, rng), goals, rules, rng)

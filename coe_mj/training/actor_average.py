"""An averaged actor for evaluation (``eval_actor_average_updates``; not the paper's).

Near the end of a long-maze run an agent's evaluations move by up to 0.06 from one epoch to the next
(docs/lab-notes.md, "A layer-normalised critic"): the policy the last update left is one draw of a
noisy trajectory through weight space. Polyak–Ruppert averaging (Polyak & Juditsky 1992) reads the
policy off the average of the recent iterates instead. Here that is an exponential moving average of
the actor's weights, ``θ̄ ← (1 − 1/n) θ̄ + (1/n) θ`` after every update (``n``: the horizon in
updates), by the same :func:`agents.base.polyak` step as the target networks (τ = 1/n). Training never
reads it: every evaluation scores it as well, on the fixed set and the around-the-wall set, as
``eval_average_*``, and the run's folder keeps it as a policy checkpoint (``actor_average.pt``) that
``coe-mj evaluate --policy`` scores like any other.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.base import polyak, target_copy
from agents.ddpg import noisy_action
from coe_mj.training.checkpoint import plain, write_checkpoint

#: the policy checkpoint of the average in a run folder
AVERAGE_CHECKPOINT = "actor_average.pt"


class ActorAverage:
    """The moving average of ``agent.actor`` over about ``updates`` updates (see the module docstring)."""

    def __init__(self, agent, updates: int):
        self.agent, self.tau = agent, 1.0 / updates
        self.actor = target_copy(agent.actor)

    def update(self) -> None:
        """One step toward the actor the last update left (call after every update)."""
        polyak(self.actor, self.agent.actor, self.tau)

    def act(self, state, goal):
        """The averaged actor's deterministic action (as ``agent.act`` without noise)."""
        return noisy_action(self.actor, self.agent.adapter, self.agent.device, state, goal, 0.0, None)

    def state_dict(self) -> dict[str, Any]:
        return self.actor.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state)

    def save_policy(self, run_dir: Path, config: dict[str, Any]) -> Path:
        """``run_dir/actor_average.pt``: the agent's policy checkpoint with the averaged actor in place of
        the actor (written atomically)."""
        agent = {**self.agent.state_dict(), "actor": self.state_dict()}
        file = Path(run_dir) / AVERAGE_CHECKPOINT
        write_checkpoint(file, {"config": plain(config), "agent": agent})
        return file


def actor_average(agent, updates: int) -> ActorAverage | None:
    """An :class:`ActorAverage` of ``agent`` where ``updates`` > 0, else None."""
    return ActorAverage(agent, updates) if updates else None


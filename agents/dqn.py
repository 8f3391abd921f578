"""DQN for goal reaching (Mnih et al., 2015), the Bellman counterpart of COE-DQN (paper appendix A).

Q(s, ·, g) ∈ (0, 1)^9 through a sigmoid, a Polyak-averaged target network, target
``γ`` on success else ``γ · max_a' Q_t(s', a', g)`` (:func:`agents.targets.bellman_target`).
Exploration is ε-greedy with ε = ``exploration_noise`` (0.2 by default): a uniformly random move with
probability ε, the greedy one otherwise; the untrained network explores the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.base import GoalAgent, adam, target_copy
from agents.networks import InputScales, QNetwork


class DQN(GoalAgent):
    name = "dqn"

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        if not adapter.n_actions:
            from coe_base.errors import ConfigError

            raise ConfigError(f"{cfg.algo} needs discrete actions; {adapter.env_id} has a continuous box "
                              f"(use a ...Discrete-v0 env)")
        self.n_actions = adapter.n_actions
        self.critic = QNetwork(InputScales(adapter), self.n_actions, cfg.net.hidden,
                               cfg.net.critic_layers, self.critic_bound).to(self.device)
        self.critic_t = target_copy(self.critic)
        self.critic_opt = adam(self.critic, cfg.net.lr_critic, cfg.net.fused_adam)

    @torch.no_grad()
    def act(self, state: np.ndarray, goal: np.ndarray, noise_std: float = 0.0,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """Greedy ``argmax_a Q(s, a, g)``, or ε-greedy with ε = ``noise_std``; indices as (B, 1)."""
        s, g = self.tensors(state, goal)
        a = self.critic(s, g).argmax(dim=-1).cpu().numpy()
        if noise_std > 0:
            explore = rng.random(a.shape) < noise_std
            a = np.where(explore, rng.integers(0, self.n_actions, size=a.shape), a)
        return a.astype(np.float64)[..., None]

    def _index(self, a: torch.Tensor) -> torch.Tensor:
        return a.reshape(-1).long()

    def q(self, s, a, g):
        return self.critic(s, g).gather(1, self._index(a)[:, None]).squeeze(1)

    def q_t(self, s, a, g):
        return self.critic_t(s, g).gather(1, self._index(a)[:, None]).squeeze(1)

    def v_t(self, s, g):
        """``max_a' Q_t(s, a', g)``."""
        return self.critic_t(s, g).max(dim=1).values

    def v(self, s, g):
        """``max_a Q(s, a, g)`` with the online network (value diagnostics)."""
        return self.critic(s, g).max(dim=1).values

    def features(self, a: torch.Tensor) -> torch.Tensor:
        return F.one_hot(self._index(a), self.n_actions).float()

    def policy_step(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        return {}  # the policy is the argmax of Q

    def target_pairs(self):
        return [(self.critic_t, self.critic)]

    def modules(self) -> dict[str, Any]:
        return {"critic": self.critic, "critic_t": self.critic_t, "critic_opt": self.critic_opt}

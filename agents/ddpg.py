"""DDPG for goal reaching (Lillicrap et al., 2015), the baseline of paper §6.2.

Actor μ(s, g), critic Q(s, a, g) ∈ (0, 1), target networks with Polyak averaging, Gaussian exploration
noise. The critic regresses on :func:`agents.targets.bellman_target`; COE-DDPG
(:class:`agents.coe.COEDDPG`) changes the target and adds the Generator and the grounding update.
With ``critic_arch=mrn`` the critic is a Metric Residual Network (:class:`agents.quasimetric.MRNCritic`,
Liu et al. 2022): DDPG+HER with the MRN critic is the variant ``ddpg-mrn``.
With ``critics=2`` (not the paper's) the critic is a pair whose smaller estimate is every value read:
the target, the actor's objective and, in COE, both factors of the composition (clipped double Q
learning, TD3's answer to maximisation bias).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from agents.base import GoalAgent, adam, step_only, target_copy
from agents.networks import Actor, Critic, InputScales, TwinCritic
from agents.quasimetric import MRNCritic

SATURATED = 3.0  # |x| beyond which the tanh head's slope is under 0.01 (tanh'(3) = 0.0099)


@torch.no_grad()
def noisy_action(actor, adapter, device, state: np.ndarray, goal: np.ndarray, noise_std: float,
                 rng: np.random.Generator | None) -> np.ndarray:
    """A deterministic actor's action with Gaussian exploration noise, clipped to the action box:
    ``clip(μ(s, g) + ε, low, high)``, ``ε ~ N(0, noise_std²)`` (every agent with a DDPG-style actor)."""
    s = torch.as_tensor(state, dtype=torch.float32, device=device)
    g = torch.as_tensor(goal, dtype=torch.float32, device=device)
    a = actor(s, g).cpu().numpy()
    if noise_std > 0:
        a = a + rng.normal(0.0, noise_std, size=a.shape)
    return np.clip(a, adapter.action_low, adapter.action_high)


def make_critic(cfg, scales: InputScales, bound: float):
    """The critic ``critic_arch`` names (``mlp``: the paper's dense network, layer-normalised with
    ``critic_layer_norm``; ``mrn``: the Metric Residual Network, :class:`agents.quasimetric.MRNCritic`),
    one or a clipped twin pair (``critics``)."""
    net = cfg.net
    if net.critic_arch == "mrn":
        def member():
            return MRNCritic(scales, net.hidden, net.critic_layers, bound, cfg.gamma)
    else:
        def member():
            return Critic(scales, net.hidden, net.critic_layers, bound, net.critic_layer_norm)
    return TwinCritic(scales, net.hidden, net.critic_layers, bound, member) if net.critics == 2 else member()


class DDPG(GoalAgent):
    """DDPG with the value scale of paper §3 (``Q = γ^steps``)."""

    name = "ddpg"

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        scales = InputScales(adapter)
        self.actor = Actor(scales, adapter.action_low, adapter.action_high, cfg.net.hidden,
                           cfg.net.actor_layers).to(self.device)
        self.critic = make_critic(cfg, scales, self.critic_bound).to(self.device)
        self.actor_t, self.critic_t = target_copy(self.actor), target_copy(self.critic)
        self.actor_opt = adam(self.actor, cfg.net.lr_actor, cfg.net.fused_adam)
        self.critic_opt = adam(self.critic, cfg.net.lr_critic, cfg.net.fused_adam)

    def act(self, state: np.ndarray, goal: np.ndarray, noise_std: float = 0.0,
            rng: np.random.Generator | None = None) -> np.ndarray:
        """``clip(μ(s, g) + ε, low, high)`` with ``ε ~ N(0, noise_std²)`` (Algorithm 3, line 4)."""
        return noisy_action(self.actor, self.adapter, self.device, state, goal, noise_std, rng)

    def q(self, s, a, g):
        return self.critic(s, a, g)

    def q_fit(self, s, a, g):
        """Both critics' estimates with ``critics=2`` (each fits the target), else ``Q(s, a, g)``."""
        return self.critic.each(s, a, g)

    def q_t(self, s, a, g):
        return self.critic_t(s, a, g)

    def v_t(self, s, g):
        """``Q_t(s, μ_t(s, g), g)``."""
        return self.critic_t(s, self.actor_t(s, g), g)

    def v(self, s, g):
        """``Q(s, μ(s, g), g)`` with the online networks (value diagnostics)."""
        return self.critic(s, self.actor(s, g), g)

    def features(self, a: torch.Tensor) -> torch.Tensor:
        return a

    def policy_step(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """Gradient ascent on Q(s, μ(s, g), g) (Algorithm 3, line 18). With ``action_l2`` > 0 the loss
        adds HER's action penalty (Andrychowicz et al. 2017), ``action_l2·mean(((μ − centre)/halfwidth)²)``,
        and with ``preact_l2`` > 0 a penalty ``preact_l2·mean(x²)`` on the tanh head's input ``x``
        (neither is the paper's). ``actor_saturation`` is the fraction of the batch whose action
        has a coordinate with ``|x| > 3``, where ``tanh'`` is under 0.01 and the critic's slope barely
        reaches the actor's weights."""
        x = self.actor.preactivation(b["state"], b["goal"])
        loss = -self.critic(b["state"], self.actor.head(x), b["goal"]).mean()
        if self.cfg.explore.action_l2 > 0:
            loss = loss + self.cfg.explore.action_l2 * torch.tanh(x).square().mean()
        if self.cfg.experimental.preact_l2 > 0:
            loss = loss + self.cfg.experimental.preact_l2 * x.square().mean()
        step_only(self.actor_opt, loss)  # the critic's weights get no gradient
        return {"actor_loss": loss.item(),
                "actor_saturation": (x.detach().abs() > SATURATED).any(-1).float().mean().item()}

    def target_pairs(self):
        return [(self.actor_t, self.actor), (self.critic_t, self.critic)]

    def modules(self) -> dict[str, Any]:
        return {"actor": self.actor, "critic": self.critic, "actor_t": self.actor_t,
                "critic_t": self.critic_t, "actor_opt": self.actor_opt, "critic_opt": self.critic_opt}

"""COE-DDPG and COE-DQN: paper appendix A (Algorithms 2 and 3) with §5.2–5.4.

:class:`COEMixin` adds to a Bellman agent (:class:`agents.ddpg.DDPG` or :class:`agents.dqn.DQN`):

* the compositional target (Algorithm 3 line 16, Algorithm 2 line 16):
  ``y = Q_t(s, a, m) · V_t(m, g)`` with ``V_t(m, g) = Q_t(m, μ_t(m, g), g)`` (DDPG) or
  ``max_a' Q_t(m, a', g)`` (DQN), the subgoal ``m = G_t(s, a, g)`` from the *target* Generator,
  evaluated as a state through the adapter's ``goal_to_state`` (position = m, velocity = 0) —
  :func:`agents.targets.coe_target` (a transition that reaches ``g`` keeps the value ``γ``);
  with in-sample subgoals and ``second_factor=stored`` the second factor is ``Q_t(s'_k, a_{k+1}, g)``,
  the action the episode took next (Transitive RL);
* ``junction=radius`` (not the paper's): each composed value times ``γ^c``, the steps a junction at a
  region goal can skip (:attr:`envs.adapter.StateGoalAdapter.junction_steps`);
* the Generator ``G(s, a, g)`` (§5.2), trained by gradient ascent on
  ``(1 − d) · Q_t(x, a, m) · V_t(m, g)``, ``m = G(s, a, g)`` (Algorithm 3 line 19, Algorithm 2 line 18),
  where the paper writes ``x = s'``; ``generator_objective="consistent"`` uses ``x = s``, the first
  factor of the critic's target. Algorithm 2 writes ``G(s, a)``; §5.2 defines ``G(s, a, g)``, used here;
* the grounding update ``Q(s, a, g = achieved goal of s') → γ`` (line 20 / 19, §5.3), as its own Adam
  step (``grounding="separate"``) or added to the critic's loss (``"joint"``); ``"none"`` leaves it
  out (an ablation: with HER the relabelled rows whose goal is their own next state already train
  ``Q(s, a, s') → γ``);
* Bellman Generator initialisation (§5.4): before the first COE update, ``generator_init_steps``
  steps fit ``G(s, a, g) ≈`` achieved goal of ``s'``, so that the first COE targets are Bellman's.

Discrete actions enter the Generator as one-hot vectors.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.base import adam, polyak, squared_error, step, target_copy
from agents.ddpg import DDPG
from agents.dqn import DQN
from agents.networks import Generator, InputScales
from agents.targets import (
    bellman_target,
    coe_target,
    combine_targets,
    composed_rows,
    composed_value,
    expectile_weights,
)


class COEMixin:
    """The COE parts of Algorithms 2 and 3, on top of a Bellman agent's q, q_t, v_t and features."""

    @classmethod
    def network_layers(cls, cfg) -> int:
        """Hidden layers built: the actor's, the critic's and the Generator's."""
        return cfg.net.actor_layers + cfg.net.critic_layers + cfg.net.generator_layers

    @property
    def batch_parts(self) -> tuple[str, ...]:
        """In-sample subgoals where the target reads them (``subgoals`` ≠ ``generator``), with the action
        taken from them for ``second_factor=stored`` (:mod:`agents.samplers`)."""
        if self.cfg.coe.subgoals == "generator":
            return ()
        return ("subgoals", "subgoal_action") if self.cfg.coe.second_factor == "stored" else ("subgoals",)

    def _init_generator(self, cfg, adapter) -> None:
        self.generator = Generator(InputScales(adapter), adapter.goal_low, adapter.goal_high, cfg.net.hidden,
                                   cfg.net.generator_layers).to(self.device)
        self.generator_t = target_copy(self.generator)
        self.generator_opt = adam(self.generator, cfg.net.lr_generator, cfg.net.fused_adam)
        self.generator_ready = False
        #: ``γ^c`` for ``junction=radius`` (c: :attr:`envs.adapter.StateGoalAdapter.junction_steps`), else 1
        self.join = self.gamma ** adapter.junction_steps if cfg.coe.junction == "radius" else 1.0

    # ---- the target ----------------------------------------------------------------------------------
    def factors(self, first_state: torch.Tensor, a: torch.Tensor, m: torch.Tensor, g: torch.Tensor,
                m_state: torch.Tensor | None = None, m_action: torch.Tensor | None = None,
                next_state: torch.Tensor | None = None,
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """The composition's two factors ``Q_t(first_state, a, m)`` and ``V_t(m_state, g)``, and with
        ``next_state`` the Bellman value ``V_t(s', g)`` (else None). ``m_state`` defaults to the subgoal as
        a state at rest (the adapter's ``goal_to_state``); with ``m_action`` (``second_factor=stored``) the
        second factor is ``Q_t(m_state, m_action, g)``. COE-DDPG evaluates all of it in one pass."""
        ms = self.adapter.goal_to_state(m, toward=g) if m_state is None else m_state
        from_m = self.v_t(ms, g) if m_action is None else self.q_t(ms, m_action, g)
        nxt = None if next_state is None else self.v_t(next_state, g)
        return self.q_t(first_state, a, m), from_m, nxt

    def critic_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """The paper's target (:meth:`paper_target`) unless the config names a stabilised form
        (:meth:`stabilised_target`)."""
        with torch.no_grad():
            if self.cfg.coe.subgoals == "generator" and self.cfg.coe.composition != "max":
                return self.paper_target(b)
            return self.stabilised_target(b)

    def paper_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """COE-DDPG's target as Algorithm 3 writes it (COE-DQN's, Algorithm 2, with ``V_t = max_a' Q_t``)::

            m = G_t(s, a, g)                                    # line 15: the target Generator's subgoal
            y = Q_t(s, a, m) · Q_t(m, μ_t(m, g), g)             # line 16: the two factors, composed
            y = γ  where s' reaches g                           # the episode ends there (§3)

        ``m`` enters the second factor as a state at rest; ``junction=radius`` multiplies by ``γ^c``
        (:attr:`join`, 1 by default)."""
        s, a, g = b["state"], b["action"], b["goal"]
        m = self.generator_t(s, self.features(a), g)
        to_m, from_m, _ = self.factors(s, a, m, g)
        return coe_target(b["terminal"], self.join * to_m, from_m, self.gamma)

    def stabilised_target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """The stabilised forms (not the paper's; docs/findings.md): a composed value per subgoal source —
        the Generator's (:meth:`through_generator`) and the batch's in-sample subgoal
        (:meth:`through_batch_subgoal`), as ``subgoals`` says — combined with the Bellman target by
        ``composition`` (:func:`agents.targets.combine_targets`)."""
        cfg, g = self.cfg, b["goal"]
        reads_bellman = cfg.coe.composition == "max" or cfg.coe.subgoals == "in-sample"
        candidates, next_value = [], None
        if cfg.coe.subgoals in ("generator", "mixed"):
            candidates.append((self.through_generator(b), None))
        if cfg.coe.subgoals in ("in-sample", "mixed"):
            value, next_value = self.through_batch_subgoal(b, reads_bellman)
            candidates.append((value, b["has_subgoal"]))
        if reads_bellman and next_value is None:
            next_value = self.v_t(b["next_state"], g)
        bellman = bellman_target(b["terminal"], next_value, self.gamma) if reads_bellman else None
        return combine_targets(b["terminal"], bellman, candidates, cfg.coe.composition, self.gamma)

    def through_generator(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """``γ^c·Q_t(s, a, m)·V_t(m, g)`` through the target Generator's subgoal ``m = G_t(s, a, g)``."""
        s, a, g = b["state"], b["action"], b["goal"]
        to_m, from_m, _ = self.factors(s, a, self.generator_t(s, self.features(a), g), g)
        return composed_value(to_m, from_m, self.join)

    def through_batch_subgoal(self, b: dict[str, torch.Tensor], with_next: bool
                              ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """In-sample subgoals (``subgoals=in-sample``): ``γ^c·Q_t(s, a, m)·V_t(s'_k, g)`` through the batch's
        subgoal ``m`` (the achieved goal of ``s'_k``, the state itself as the second factor's start) —
        ``Q_t(s'_k, a_{k+1}, g)`` with ``second_factor=stored`` — and ``V_t(s', g)`` if ``with_next``."""
        to_m, from_m, nxt = self.factors(b["state"], b["action"], b["subgoal"], b["goal"], b["subgoal_state"],
                                         b.get("subgoal_action"), b["next_state"] if with_next else None)
        return composed_value(to_m, from_m, self.join), nxt

    def critic_loss(self, q: torch.Tensor, y: torch.Tensor, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """MSE; under ``composition=expectile`` the rows whose target is composed
        (:func:`agents.targets.composed_rows`) are weighted by the expectile loss."""
        if self.cfg.coe.composition != "expectile":
            return squared_error(q, y)
        c = self.cfg.coe
        rows = composed_rows(b["terminal"], None if c.subgoals != "in-sample" else b["has_subgoal"])
        w = torch.where(rows, expectile_weights(q.detach(), y, c.expectile), torch.ones_like(q))
        return squared_error(q, y, w)

    # ---- learning ----------------------------------------------------------------------------------
    def prepare(self, sample) -> dict[str, float]:
        """Bellman Generator initialisation (§5.4): fit G(s, a, g) ≈ achieved goal of s'."""
        if self.generator_ready:
            return {}
        losses = []
        for _ in range(self.cfg.coe.generator_init_steps):
            b = sample()
            m = self.generator(b["state"], self.features(b["action"]), b["goal"])
            loss = F.mse_loss(m, b["next_achieved"])
            step(self.generator_opt, loss)
            losses.append(loss.item())
        self.generator_t.load_state_dict(self.generator.state_dict())
        self.generator_ready = True
        return {"generator_init_loss_first": losses[0] if losses else float("nan"),
                "generator_init_loss_last": losses[-1] if losses else float("nan")}

    def critic_step(self, b: dict[str, torch.Tensor], y: torch.Tensor) -> dict[str, float]:
        if self.cfg.coe.grounding == "joint":
            q = self.q_fit(torch.cat([b["state"], b["state"]]), torch.cat([b["action"], b["action"]]),
                           torch.cat([b["goal"], b["next_achieved"]]))
            n = len(y)
            critic_loss = self.critic_loss(q[..., :n], y, b)
            grounding_loss = squared_error(q[..., n:], torch.full_like(y, self.gamma))
            step(self.critic_opt, critic_loss + grounding_loss)
        else:
            critic_loss = self.critic_loss(self.q_fit(b["state"], b["action"], b["goal"]), y, b)
            step(self.critic_opt, critic_loss)
            if self.cfg.coe.grounding == "none":
                return {"critic_loss": critic_loss.item()}
            grounding_loss = self.grounding_step(b)
        return {"critic_loss": critic_loss.item(), "grounding_loss": grounding_loss.item()}

    def grounding_step(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """Q(s, a, achieved goal of s') → γ (§5.3)."""
        q = self.q_fit(b["state"], b["action"], b["next_achieved"])
        loss = squared_error(q, torch.full(q.shape[-1:], self.gamma, dtype=q.dtype, device=q.device))
        step(self.critic_opt, loss)
        return loss

    def trains_generator(self) -> bool:
        """``generator_training``: ``always``, or (``auto``) when the critic's target reads the Generator."""
        cfg = self.cfg
        return cfg.coe.generator_training == "always" or cfg.coe.subgoals != "in-sample"

    def extra_steps(self, b: dict[str, torch.Tensor]) -> dict[str, float]:
        """The Generator's ascent on (1 − d)·Q_t(x, a, m)·V_t(m, g), m = G(s, a, g); none where
        :meth:`trains_generator` says the Generator feeds nothing that learns."""
        if not self.trains_generator():
            return {}
        first = b["next_state"] if self.cfg.coe.generator_objective == "paper" else b["state"]
        m = self.generator(b["state"], self.features(b["action"]), b["goal"])
        to_m, from_m, _ = self.factors(first, b["action"], m, b["goal"])  # target nets: no parameter grads
        value = (~b["terminal"]).float() * to_m * from_m
        loss = -value.mean()
        step(self.generator_opt, loss)
        return {"generator_loss": loss.item(), "subgoal_value": value.mean().item()}

    def update_targets(self) -> None:
        super().update_targets()
        if self.trains_generator():
            polyak(self.generator_t, self.generator, self.cfg.tau)

    @torch.no_grad()
    def subgoal(self, state: np.ndarray, action: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """G(s, a, g): the subgoal the critic's target composes through."""
        s, a, g = self.tensors(state, action, goal)
        return self.generator(s, self.features(a), g).cpu().numpy()

    # ---- checkpoints -------------------------------------------------------------------------------
    def modules(self) -> dict[str, Any]:
        return {**super().modules(), "generator": self.generator, "generator_t": self.generator_t,
                "generator_opt": self.generator_opt}

    def state_dict(self) -> dict[str, Any]:
        return {**super().state_dict(), "generator_ready": self.generator_ready}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        super().load_state_dict(d)
        self.generator_ready = bool(d["generator_ready"])


class COEDDPG(COEMixin, DDPG):
    """COE-DDPG (Algorithm 3)."""

    name = "coe-ddpg"

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self._init_generator(cfg, adapter)

    def factors(self, first_state, a, m, g, m_state=None, m_action=None, next_state=None):
        """:meth:`COEMixin.factors` in one pass of the target actor (over ``s'`` and the subgoal's state,
        where each needs an action) and one of the target critic (over ``(s', μ_t(s', g), g)``,
        ``(s, a, m)`` and ``(m, μ_t(m, g), g)``): the same values bit for bit, ~16% faster
        (tests/test_stable_coe.py)."""
        n, ms = len(m), self.adapter.goal_to_state(m, toward=g) if m_state is None else m_state
        acting = ([] if next_state is None else [next_state]) + ([ms] if m_action is None else [])
        acts = list(self.actor_t(torch.cat(acting), torch.cat([g] * len(acting))).split(n)) if acting else []
        m_action = acts.pop() if m_action is None else m_action
        states, actions, goals = [first_state, ms], [a, m_action], [m, g]
        if next_state is not None:
            states, actions, goals = [next_state, *states], [acts.pop(), *actions], [g, *goals]
        q = self.critic_t(torch.cat(states), torch.cat(actions), torch.cat(goals)).split(n, dim=-1)
        return (q[0], q[1], None) if next_state is None else (q[1], q[2], q[0])


class COEDQN(COEMixin, DQN):
    """COE-DQN (Algorithm 2)."""

    name = "coe-dqn"

    def __init__(self, cfg, adapter):
        super().__init__(cfg, adapter)
        self._init_generator(cfg, adapter)

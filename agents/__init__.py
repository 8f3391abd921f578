"""Deep goal-conditioned agents: DDPG and COE-DDPG (paper §5, appendix A, Algorithm 3).

* :mod:`agents.networks` — actor μ(s, g), critic Q(s, a, g), Generator G(s, a, g)
* :mod:`agents.targets`  — the Bellman and COE targets, the one place each equation lives
* :mod:`agents.replay`   — the preallocated replay buffer
* :mod:`agents.ddpg`     — DDPG, and :mod:`agents.coe_ddpg` — COE-DDPG on top of it
"""

from __future__ import annotations


def make_agent(cfg, adapter):
    """The agent named by ``cfg.algo``."""
    from agents.coe_ddpg import COEDDPG
    from agents.ddpg import DDPG

    return {"ddpg": DDPG, "coe-ddpg": COEDDPG}[cfg.algo](cfg, adapter)

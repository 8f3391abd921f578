"""Deep goal-conditioned agents: DDPG, DQN and their COE forms (paper §5, appendix A, Algorithms 2-3).

* :mod:`agents.networks` — actor μ(s, g), critic Q(s, a, g), Q-network Q(s, ·, g), Generator G(s, a, g)
* :mod:`agents.targets`  — the Bellman and COE targets, the one place each equation lives
* :mod:`agents.base`     — the update every agent shares; :mod:`agents.ddpg`, :mod:`agents.dqn`
* :mod:`agents.coe`      — the COE parts (Generator, grounding, Bellman init): COE-DDPG and COE-DQN
* :mod:`agents.replay`, :mod:`agents.her` — the replay buffer and hindsight relabelling
* :mod:`agents.protocol` — what the trainer calls on an agent; a user's ``package.module:Class``
"""

from __future__ import annotations

CONTINUOUS_ALGOS = ("ddpg", "coe-ddpg")
DISCRETE_ALGOS = ("dqn", "coe-dqn")


def make_agent(cfg, adapter):
    """The agent named by ``cfg.algo``: a built-in name, or a user's ``package.module:Class`` (checked
    against the protocol of :mod:`agents.protocol`)."""
    from agents.protocol import check_agent, is_user_algo, load_agent_class

    if is_user_algo(cfg.algo):
        agent = load_agent_class(cfg.algo)(cfg, adapter)
        check_agent(agent, cfg.value_diagnostics)
        return agent
    from agents.coe import COEDDPG, COEDQN
    from agents.ddpg import DDPG
    from agents.dqn import DQN

    return {"ddpg": DDPG, "coe-ddpg": COEDDPG, "dqn": DQN, "coe-dqn": COEDQN}[cfg.algo](cfg, adapter)

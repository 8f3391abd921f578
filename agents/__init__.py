"""Deep goal-conditioned agents: DDPG, DQN and their COE forms (paper §5, appendix A, Algorithms 2-3),
and the field's composition-aware agents beside them.

* :mod:`agents.networks` — actor μ(s, g), critic Q(s, a, g), Q-network Q(s, ·, g), Generator G(s, a, g)
* :mod:`agents.targets`  — the Bellman and COE targets, the one place each equation lives
* :mod:`agents.base`     — the update every agent shares; :mod:`agents.ddpg`, :mod:`agents.dqn`
* :mod:`agents.coe`      — the COE parts (Generator, grounding, Bellman init): COE-DDPG and COE-DQN
* :mod:`agents.replay`, :mod:`agents.her` — the replay buffer and hindsight relabelling
* :mod:`agents.samplers` — the batches, built from the parts an agent declares (``batch_parts``)
* :mod:`agents.quasimetric` — the IQE and MRN distance heads; :mod:`agents.qrl`, :mod:`agents.crl`,
  :mod:`agents.trl` — the field's composition-aware agents (QRL, Contrastive RL, Transitive RL)
* :mod:`agents.protocol` — what the trainer calls on an agent; a user's ``package.module:Class``
"""

from __future__ import annotations

#: every built-in algorithm: its name, the class that implements it (``module:Class``) and whether its
#: actions are discrete; config validation, ``--algo``'s choices and :func:`make_agent` read this table
BUILTIN: dict[str, tuple[str, bool]] = {
    "ddpg": ("agents.ddpg:DDPG", False),
    "coe-ddpg": ("agents.coe:COEDDPG", False),
    "dqn": ("agents.dqn:DQN", True),
    "coe-dqn": ("agents.coe:COEDQN", True),
    "qrl": ("agents.qrl:QRL", False),
    "crl": ("agents.crl:CRL", False),
    "trl": ("agents.trl:TRL", False),
}
CONTINUOUS_ALGOS = tuple(k for k, (_, d) in BUILTIN.items() if not d)
DISCRETE_ALGOS = tuple(k for k, (_, d) in BUILTIN.items() if d)


def agent_class(algo: str) -> type:
    """The class of ``algo``: a built-in name of :data:`BUILTIN`, or a user's ``package.module:Class``."""
    from agents.protocol import is_user_algo, load_agent_class

    if is_user_algo(algo):
        return load_agent_class(algo)
    import importlib

    module, _, name = BUILTIN[algo][0].partition(":")
    return getattr(importlib.import_module(module), name)


def make_agent(cfg, adapter):
    """The agent named by ``cfg.algo``: a built-in name, or a user's ``package.module:Class`` (checked
    against the protocol of :mod:`agents.protocol`)."""
    from agents.protocol import check_agent, is_user_algo

    agent = agent_class(cfg.algo)(cfg, adapter)
    if is_user_algo(cfg.algo):
        check_agent(agent, cfg.value_diagnostics)
    return agent

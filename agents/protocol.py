"""What an agent must provide to train on the benchmark's protocol, and how a user's agent is found.

The trainer (:mod:`coe_mj.training.trainer`) calls, on every agent, ours and yours alike:

==========================================  =======================================================
``Agent(cfg, adapter)``                     build networks and optimisers (``cfg``: the run's
                                            ``TrainConfig``; ``adapter``: :mod:`envs.adapter`)
``act(state, goal, noise_std, rng)``        actions for a batch of states and goals (numpy in, numpy
                                            out); ``noise_std > 0`` while collecting, ``0`` to
                                            evaluate (then ``rng`` may be None)
``prepare(sample)``                         once, before the first update; ``sample()`` draws a batch
``update(batch) -> dict[str, float]``       one gradient update on a batch of tensors (``state``,
                                            ``action``, ``next_state``, ``goal``, ``next_achieved``,
                                            ``terminal``, …), returning the losses to log
``modules() -> dict[str, Module|Optimizer]`` what a checkpoint holds: every network and optimiser
``state_dict()`` / ``load_state_dict(d)``   the modules' states (a checkpoint's ``agent`` entry)
``device``, ``name``                        the torch device batches go to; a name for messages
``value(state, goal) -> ndarray``           ``V(s, g)`` in ``(0, 1]`` for the value diagnostics
                                            (with ``gamma``); only when ``value_diagnostics`` is on
``subgoal(state, action, goal)``            the subgoal drawn in videos, or None
==========================================  =======================================================

:class:`AgentBase` supplies all but ``act``, ``update``, ``modules`` and ``value``; subclass it and
write those three (four with the value diagnostics). ``--algo package.module:Class`` names such a class;
:func:`load_agent_class` imports it (from the current folder too, as ``python -m`` would) and checks
the protocol with one line naming what is missing.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

from coe_base.device import resolve_device
from coe_base.errors import ConfigError

#: the methods the trainer calls on every agent (``value`` only with the value diagnostics)
REQUIRED = ("act", "update", "prepare", "modules", "state_dict", "load_state_dict", "subgoal")


class AgentBase:
    """Defaults for every agent: the device, the checkpoint's state from :meth:`modules`, no
    preparation and no subgoal. Subclasses write ``act``, ``update`` and ``modules`` (and ``value`` for
    the value diagnostics)."""

    name = "agent"

    def __init__(self, cfg, adapter):
        self.cfg = cfg
        self.adapter = adapter
        self.device = resolve_device(cfg.device)
        self.gamma = float(cfg.gamma)

    def prepare(self, sample) -> dict[str, float]:
        """Called once before the first update with a batch sampler."""
        return {}

    def subgoal(self, state, action, goal):
        """The subgoal this agent composes through (None without one)."""
        return None

    def modules(self) -> dict[str, Any]:
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        return {k: m.state_dict() for k, m in self.modules().items()}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(d[k])


def is_user_algo(algo: str) -> bool:
    """``package.module:Class``, not one of the built-in names."""
    return ":" in algo


def import_user_module(name: str):
    """``import name``, or else from the current folder (as ``python -m`` would find it). A module that
    is nowhere is a ``ModuleNotFoundError`` saying where it was looked for; an error inside the module
    propagates."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name != name.split(".")[0]:
            raise ImportError(f"{name} imports a missing module: {e}") from None
    if os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name.split(".")[0]:
                raise ImportError(f"{name} imports a missing module: {e}") from None
    raise ModuleNotFoundError(f"no module {name!r} on the path or in the current folder {os.getcwd()!r}")


def load_agent_class(spec: str) -> type:
    """The class that ``package.module:Class`` names, checked against the protocol (:data:`REQUIRED`).
    The module is imported as it is, or else from the current folder."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"--algo {spec!r}: a user agent is named package.module:Class")
    try:
        module = import_user_module(module_name)
    except ModuleNotFoundError as e:
        raise ConfigError(f"--algo {spec!r}: {e}") from None
    except Exception as e:  # the user's module raised while importing
        raise ConfigError(f"--algo {spec!r}: importing {module_name!r} failed: {type(e).__name__}: {e}"
                          ) from None
    cls = getattr(module, attr, None)
    if not isinstance(cls, type):
        raise ConfigError(f"--algo {spec!r}: {module_name!r} has no class {attr!r}")
    missing = [m for m in REQUIRED if not callable(getattr(cls, m, None))]
    if missing:
        raise ConfigError(f"--algo {spec!r}: {attr} lacks {', '.join(missing)} (the agent protocol, "
                          f"agents/protocol.py; subclass agents.protocol.AgentBase for the defaults)")
    return cls


def check_agent(agent, value_diagnostics: bool) -> None:
    """What can only be checked on the built agent: its ``device`` and ``name``, and ``value`` and
    ``gamma`` when the value diagnostics are on."""
    missing = [a for a in ("device", "name") if not hasattr(agent, a)]
    if value_diagnostics:
        missing += [a for a in ("value", "gamma") if not hasattr(agent, a)]
    if missing:
        hint = " (or --set value_diagnostics=false)" if value_diagnostics else ""
        raise ConfigError(f"agent {type(agent).__name__} lacks {', '.join(missing)} (the agent protocol, "
                          f"agents/protocol.py){hint}")

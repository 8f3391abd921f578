"""The optimiser every agent here builds: ``torch.optim.Adam`` with a direct fused step.

The one place that reaches into PyTorch's private API (``torch._fused_adam_`` and the ``__wrapped__``
of ``Optimizer``'s methods). Where that API is missing (another PyTorch), :meth:`Adam.direct_step` is
plain ``step()``, the same update; ``tests/test_agents.py`` checks the direct step against torch's own
fused Adam bit for bit.
"""

from __future__ import annotations

import torch
from torch import nn

#: whether this PyTorch has the fused kernel the direct step calls
FUSED_KERNEL = hasattr(torch, "_fused_adam_")


def _unwrapped(fn):
    """``Optimizer``'s method without its ``torch._disable_dynamo`` wrapper, where it has one."""
    return getattr(fn, "__wrapped__", fn)


class Adam(torch.optim.Adam):
    """``torch.optim.Adam`` with :meth:`direct_step`: the fused step (``fused=True``) as the fused
    path's own two calls, ``step += 1`` on every parameter's counter and ``torch._fused_adam_``, on
    lists built once, without the ``Optimizer.step`` wrapper around them (step hooks, the profiler's
    ``record_function``, grad-mode contexts, regrouping the tensors by device on every call). The
    update, the states it makes on the first step and the checkpoints are torch's, bit for bit
    (tests/test_agents.py), at ~110 µs instead of ~210-320 µs per step of a 34k-parameter network on
    this CPU: at the ``fast`` preset's width (128) an update is small matrix products, and DDPG makes
    two optimiser steps per update, COE-DDPG four. ``step`` is torch's, unchanged; step hooks are not
    run by :meth:`direct_step` (nothing here registers one).

    ``add_param_group``, ``zero_grad``, ``state_dict`` and ``load_state_dict`` are torch's own code
    without its ``torch._disable_dynamo`` wrapper, which imports ``torch._dynamo`` on the first call:
    2.8-6.5 s of every process that builds an optimiser on this machine (the demo's two, each sweep
    job, each CLI call), for a compiler nothing here uses. (Under ``torch.compile`` the wrapper kept
    these calls out of the graph; nothing compiles them here.)"""

    def __init__(self, params, lr: float, fused: bool = True):
        super().__init__(params, lr=lr, fused=fused)
        self._direct: tuple[list, list, list] | None = None

    def add_param_group(self, param_group: dict) -> None:
        _unwrapped(torch.optim.Optimizer.add_param_group)(self, param_group)

    def state_dict(self) -> dict:
        return _unwrapped(torch.optim.Optimizer.state_dict)(self)

    def load_state_dict(self, state_dict) -> None:
        _unwrapped(torch.optim.Optimizer.load_state_dict)(self, state_dict)
        self._direct = None

    def zero_grad(self, set_to_none: bool = True) -> None:
        _unwrapped(torch.optim.Optimizer.zero_grad)(self, set_to_none)

    def direct_step(self) -> None:
        """``step()``, made directly where it is plain fused Adam on one parameter group of float
        tensors with every gradient present (else through ``step``)."""
        group = self.param_groups[0]
        params = group["params"]
        plain = FUSED_KERNEL and len(self.param_groups) == 1 and group["fused"] and not (
            group["amsgrad"] or group["differentiable"] or group["maximize"] or group["weight_decay"])
        grads = [p.grad for p in params]
        if not plain or any(g is None for g in grads) or any(not p.is_floating_point() for p in params):
            self.step()
            return
        if self._direct is None:
            states = [self.state[p] for p in params]
            if not any(states):  # the first step: the states torch.optim.Adam makes (its _init_group)
                for p, st in zip(params, states, strict=True):
                    st["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                    st["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    st["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            elif not all(states):
                self.step()
                return
            self._direct = ([st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states],
                            [st["step"] for st in states])
        exp_avgs, exp_avg_sqs, steps = self._direct
        beta1, beta2 = group["betas"]
        with torch.no_grad():
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False,
                               lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0, eps=group["eps"],
                               maximize=False, grad_scale=None, found_inf=None)


def adam(net: nn.Module, lr: float, fused: bool = True) -> torch.optim.Optimizer:
    """Adam (the paper's optimiser, §6.2); ``fused``: PyTorch's single-kernel implementation (made
    directly by :class:`Adam`), the same algorithm as the per-tensor loop (its default on CPU) with
    different rounding in the last bits, and several times faster per step on this CPU
    (``scripts/bench_agents.py``)."""
    return Adam(net.parameters(), lr=lr, fused=fused)

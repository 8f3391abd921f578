"""The torch device a run asks for: one rule for the tabular code and the agents."""

from __future__ import annotations

import torch

from coe_base.errors import ConfigError


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``"auto"``/``None``: CUDA when there is one, else CPU."""
    if device is None or device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise ConfigError(f"unknown device {device!r}; use auto, cpu or cuda") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device {device!r} asked for, but torch sees no CUDA device; use auto or cpu")
    return dev

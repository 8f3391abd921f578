"""Checkpoints of a training run: one file, ``DIR/checkpoint.pt``, replaced atomically after each epoch."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from coe_mj.artifacts import atomic_write_bytes
from coe_mj.errors import ConfigError

CHECKPOINT = "checkpoint.pt"


def save_checkpoint(run_dir: Path, payload: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(Path(run_dir) / CHECKPOINT, buf.getvalue())


def checkpoint_path(path: Path) -> Path:
    path = Path(path)
    file = path / CHECKPOINT if path.is_dir() else path
    if not file.is_file():
        raise ConfigError(f"no checkpoint at {str(path)!r} (expected {str(file)!r}); train first, "
                          f"or name a run folder that holds {CHECKPOINT}")
    return file


def load_checkpoint(path: Path) -> dict[str, Any]:
    file = checkpoint_path(path)
    try:
        return torch.load(file, map_location="cpu", weights_only=False)
    except Exception as e:  # a damaged file: say which
        raise ConfigError(f"checkpoint {str(file)!r} cannot be read: {e}") from None


def agent_from_checkpoint(path: Path, adapter=None, device: str = "cpu"):
    """The trained agent of a run folder (or checkpoint file) and its config; ``adapter`` defaults to
    the run's env's."""
    from agents import make_agent
    from coe_mj.config import TrainConfig
    from envs.adapter import make_adapter

    ckpt = load_checkpoint(path)
    cfg = TrainConfig.from_dict({**ckpt["config"], "device": device})
    if adapter is None:
        adapter = make_adapter(cfg.env, cfg.env_kwargs)
    elif cfg.env != adapter.env_id:
        raise ConfigError(f"checkpoint was trained on {cfg.env!r}, not {adapter.env_id!r}")
    agent = make_agent(cfg, adapter)
    agent.load_state_dict(ckpt["agent"])
    return agent, cfg


def policy_from_checkpoint(path: Path, adapter, device: str = "cpu"):
    """A video policy from a run: deterministic actions, and the Generator's subgoal G(s, μ(s,g), g)."""
    agent, _ = agent_from_checkpoint(path, adapter, device)

    def act(obs: dict) -> tuple[np.ndarray, np.ndarray | None]:
        s, g = adapter.state(obs)[None], adapter.goal(obs)[None]
        a = agent.act(s, g)
        sub = agent.subgoal(s, a, g)
        return a[0], None if sub is None else sub[0]

    return act


def read_config(run_dir: Path) -> dict[str, Any]:
    file = Path(run_dir) / "config.json"
    if not file.is_file():
        raise ConfigError(f"no config.json in {str(run_dir)!r}: not a training run folder")
    return json.loads(file.read_text())["config"]

"""Checkpoints of SB3's runs in ``coe-mj compare``: ``RUN/sb3_checkpoint.pt``, replaced atomically after
every evaluation, so that an interrupted comparison resumes an SB3 run at its last evaluation instead of
training it again from the start (a 400k-step TQC+HER run in PointMaze_Large takes about an hour of
one core here).

The file is data only, like the training checkpoints (:mod:`coe_mj.training.checkpoint`, format 2), and
is read with ``torch.load(weights_only=True)``: SB3's own ``save``/``load`` cloudpickle parts of the model
and pickle the replay buffer, so loading them from a run folder could run code. It holds

- the state dicts SB3 itself saves (``model._get_torch_save_params()``: the policy with its target
  networks, the optimisers; for SAC and TQC the entropy coefficient and its optimiser);
- the HER replay buffer's arrays (the filled part), its write position and episode bookkeeping;
- the counters SB3's schedules read (``num_timesteps``, ``_n_updates`` for TD3's policy delay,
  ``_episode_num``), numpy's and torch's global RNG states and the training env's RNG;
- the curve so far and the settings the run was made with: a checkpoint made with other settings is
  not resumed (the run starts again).

A resumed SB3 run is the same run statistically, not bit for bit (our runs resume exactly,
tests/test_trainer.py): the training env's episode in progress at the checkpoint is not restored. The
buffer truncates that episode (SB3's ``truncate_last_trajectory``, its own way to load a buffer saved
mid-episode) and the resumed run starts a new one, from the env's seeded first reset, after which the
env's RNG continues from where it was.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from coe_base.errors import ConfigError
from coe_mj.training.checkpoint import load_checkpoint, plain, write_checkpoint

SB3_CHECKPOINT = "sb3_checkpoint.pt"
SB3_KEYS = ("format", "settings", "progress", "counters", "state_dicts", "variables", "replay", "rng")
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")
#: the HER buffer's per-slot arrays (``observations`` and ``next_observations`` are dicts of them)
REPLAY_ARRAYS = ("actions", "rewards", "dones", "timeouts", "ep_start", "ep_length")


def _env_generators(model) -> list[np.random.Generator]:
    """The training env's RNGs: its base env's and those of envs it holds (PointMaze's point env)."""
    base = model.env.envs[0].unwrapped
    held = [v for v in vars(base).values() if isinstance(v, gym.Env) and v is not base]
    return [e.np_random for e in (base, *held)]


def _replay_state(buffer) -> dict[str, Any]:
    n = buffer.buffer_size if buffer.full else buffer.pos
    arrays = {f"observations.{k}": v[:n] for k, v in buffer.observations.items()}
    arrays |= {f"next_observations.{k}": v[:n] for k, v in buffer.next_observations.items()}
    arrays |= {k: getattr(buffer, k)[:n] for k in REPLAY_ARRAYS}
    return {"arrays": {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in arrays.items()},
            "pos": int(buffer.pos), "full": bool(buffer.full),
            "current_ep_start": torch.from_numpy(buffer._current_ep_start.copy())}


def _target(buffer, key: str) -> np.ndarray:
    if "." in key:
        which, name = key.split(".", 1)
        return getattr(buffer, which)[name]
    return getattr(buffer, key)


def _load_replay(buffer, state: dict[str, Any], where: str) -> None:
    arrays = state["arrays"]
    want = {f"{w}.{k}" for w in ("observations", "next_observations") for k in buffer.observations}
    want |= set(REPLAY_ARRAYS)
    if set(arrays) != want:
        raise ConfigError(f"{where}: its replay buffer holds {sorted(arrays)}, this run's holds "
                          f"{sorted(want)}")
    for key, saved in arrays.items():
        target = _target(buffer, key)
        if tuple(saved.shape[1:]) != target.shape[1:] or saved.shape[0] > target.shape[0]:
            raise ConfigError(f"{where}: replay array {key!r} has shape {list(saved.shape)}, this run's "
                              f"buffer holds {list(target.shape)}")
        target[:saved.shape[0]] = saved.numpy()
    buffer.pos, buffer.full = int(state["pos"]), bool(state["full"])
    buffer._current_ep_start[:] = state["current_ep_start"].numpy()
    with warnings.catch_warnings():  # it warns that it truncates, which is what it is called for
        warnings.simplefilter("ignore")
        buffer.truncate_last_trajectory()


def _numpy_state() -> list[Any]:
    name, key, pos, has_gauss, gauss = np.random.get_state()  # SB3 draws from numpy's global RNG
    return [name, key.tolist(), int(pos), int(has_gauss), float(gauss)]


def save_sb3(file: Path, model, settings: dict[str, Any], progress: dict[str, Any]) -> None:
    """Write ``model``'s training state with ``progress`` (the curve so far) to ``file``, atomically."""
    from stable_baselines3.common.save_util import recursive_getattr as _get

    names, variables = model._get_torch_save_params()
    write_checkpoint(Path(file), {
        "settings": plain(settings), "progress": plain(progress),
        "counters": {k: int(getattr(model, k)) for k in COUNTERS},
        "state_dicts": {n: _get(model, n).state_dict() for n in names},
        "variables": {n: _get(model, n).detach().clone() for n in variables},
        "replay": _replay_state(model.replay_buffer),
        "rng": {"numpy": _numpy_state(), "torch": torch.get_rng_state(),
                "env": [plain(g.bit_generator.state) for g in _env_generators(model)]}})


def resume_sb3(file: Path, model, settings: dict[str, Any]) -> dict[str, Any] | None:
    """Load ``file`` into ``model`` (just built, with the run's seed) and return the saved progress; None
    when there is no checkpoint or it was made with other settings (the run then starts again)."""
    file = Path(file)
    if not file.is_file():
        return None
    ckpt = load_checkpoint(file, keys=SB3_KEYS, allowed=SB3_KEYS)
    if ckpt["settings"] != plain(settings):
        return None
    where = f"SB3 checkpoint {str(file)!r}"
    from stable_baselines3.common.save_util import recursive_getattr as _get

    names, variables = model._get_torch_save_params()
    if set(ckpt["state_dicts"]) != set(names) or set(ckpt["variables"]) != set(variables):
        raise ConfigError(f"{where} holds the state dicts {sorted(ckpt['state_dicts'])} and variables "
                          f"{sorted(ckpt['variables'])}; this {type(model).__name__} saves "
                          f"{sorted(names)} and {sorted(variables)}")
    try:
        for n in names:
            _get(model, n).load_state_dict(ckpt["state_dicts"][n])
    except (RuntimeError, ValueError, KeyError) as e:
        raise ConfigError(f"{where} does not fit this run's networks: {str(e).splitlines()[0]}") from None
    for n in variables:
        _get(model, n).data.copy_(ckpt["variables"][n])
    _load_replay(model.replay_buffer, ckpt["replay"], where)
    for k in COUNTERS:
        setattr(model, k, int(ckpt["counters"][k]))
    # the first reset takes the seed the model was built with; the env's RNG then continues as saved
    model._last_obs = model.env.reset()
    model._last_episode_starts = np.ones((model.env.num_envs,), dtype=bool)
    for g, state in zip(_env_generators(model), ckpt["rng"]["env"], strict=True):
        g.bit_generator.state = state
    name, key, pos, has_gauss, gauss = ckpt["rng"]["numpy"]
    np.random.set_state((name, np.array(key, dtype=np.uint32), pos, has_gauss, gauss))
    torch.set_rng_state(ckpt["rng"]["torch"])
    return ckpt["progress"]

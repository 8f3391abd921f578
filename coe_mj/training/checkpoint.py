"""Checkpoints of a training run: one file, ``DIR/checkpoint.pt``, replaced atomically after each epoch.

The file holds data only (format 2): tensors, numbers, strings, lists, tuples and dicts — the replay
buffer's arrays as tensors, the config and progress as plain JSON values, numpy's RNG state as ints. It
is read with ``torch.load(weights_only=True)``, which builds nothing but those types: a file that would
import anything else (a pickled ``os.system``, say) is refused before a single object of it is made.
Checkpoints written before format 2 pickled numpy arrays, which that reader refuses too; a file you made
yourself can be converted once with ``coe-mj upgrade-checkpoint PATH --trusted``.

What is loaded is checked against what it is loaded into (:func:`check_agent_state`,
:func:`check_replay_state`): a key missing or extra, a tensor of another shape (a network of another size,
another env), a config that is not the run folder's — each is one :class:`ConfigError` naming it.
"""

from __future__ import annotations

import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_bytes

CHECKPOINT = "checkpoint.pt"
FORMAT = 2
#: What a training checkpoint holds; a policy (``coe-mj video``) needs only ``format``, ``config``, ``agent``.
TRAINING_KEYS = ("format", "config", "progress", "agent", "replay", "rng", "torch_rng")
POLICY_KEYS = ("format", "config", "agent")
#: what a training checkpoint may hold beside :data:`TRAINING_KEYS` (``eval_actor_average_updates``)
OPTIONAL_KEYS = ("actor_average",)


def plain(x: Any) -> Any:
    """``x`` as plain JSON values (numpy scalars become Python numbers): the parts that are not tensors."""
    return json.loads(json.dumps(x, default=lambda o: o.item() if hasattr(o, "item") else str(o)))


def arrays_to_tensors(d: dict[str, Any]) -> dict[str, Any]:
    return {k: torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v
            for k, v in d.items()}


def tensors_to_arrays(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in d.items()}


def save_checkpoint(run_dir: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (see :data:`TRAINING_KEYS`) as ``run_dir/checkpoint.pt``, format 2."""
    write_checkpoint(Path(run_dir) / CHECKPOINT, payload)


def write_checkpoint(file: Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``file`` atomically as format 2; it must hold data only."""
    buf = io.BytesIO()
    torch.save({"format": FORMAT, **payload}, buf)
    atomic_write_bytes(file, buf.getvalue())


def key_difference(want, got, shown: int | None = None) -> str:
    """``"missing [...]; unexpected [...]"`` for the keys ``got`` lacks and has beyond ``want`` (at most
    ``shown`` of each), ``""`` when they are the same."""
    missing, extra = sorted(set(want) - set(got)), sorted(set(got) - set(want))
    parts = [f"missing {missing[:shown]}"] if missing else []
    parts += [f"unexpected {extra[:shown]}"] if extra else []
    return "; ".join(parts)


def checkpoint_path(path: Path) -> Path:
    path = Path(path)
    file = path / CHECKPOINT if path.is_dir() else path
    if not file.is_file():
        raise ConfigError(f"no checkpoint at {str(path)!r} (expected {str(file)!r}); train first, "
                          f"or name a run folder that holds {CHECKPOINT}")
    return file


def _refusal(file: Path, error: Exception) -> ConfigError:
    """Why ``torch.load(weights_only=True)`` refused ``file``, without building anything from it."""
    try:
        names = torch.serialization.get_unsafe_globals_in_checkpoint(str(file))
    except Exception:  # not even a readable archive
        first = str(error).strip().splitlines()
        return ConfigError(f"checkpoint {str(file)!r} cannot be read (truncated or corrupt?): "
                           f"{first[0] if first else type(error).__name__}")
    if names and all(n.split(".")[0] == "numpy" for n in names):
        return ConfigError(f"checkpoint {str(file)!r} was written before checkpoint format {FORMAT} (it "
                           f"pickles numpy arrays); if you made it yourself, convert it once with "
                           f"`coe-mj upgrade-checkpoint {file} --trusted`")
    shown = ", ".join(names[:4]) + (" ..." if len(names) > 4 else "")
    return ConfigError(f"checkpoint {str(file)!r} is not a data-only coe-mj checkpoint: loading it would "
                       f"import {shown or 'code'}; refused, nothing of it was run")


def load_checkpoint(path: Path, keys: tuple[str, ...] = TRAINING_KEYS,
                    allowed: tuple[str, ...] = (*TRAINING_KEYS, *OPTIONAL_KEYS)) -> dict[str, Any]:
    """The checkpoint at ``path`` (a run folder or the file), read as data only; it must hold ``keys``
    and nothing outside ``allowed`` (a training checkpoint's :data:`TRAINING_KEYS`; an SB3 run's
    :data:`coe_mj.experiments.sb3_resume.SB3_KEYS`)."""
    file = checkpoint_path(path)
    if file.is_file() and not zipfile.is_zipfile(file):  # what torch.save writes is a zip archive
        raise ConfigError(f"checkpoint {str(file)!r} cannot be read (truncated or corrupt?): not a torch "
                          f"archive")
    try:
        ckpt = torch.load(file, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        raise _refusal(file, e) from None
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile, KeyError, IndexError) as e:
        msg = str(e).strip().splitlines()
        detail = "not a torch archive" if isinstance(e, IndexError) else msg[0] if msg else type(e).__name__
        raise ConfigError(f"checkpoint {str(file)!r} cannot be read (truncated or corrupt?): {detail}"
                          ) from None
    if not isinstance(ckpt, dict):
        raise ConfigError(f"checkpoint {str(file)!r} holds a {type(ckpt).__name__}, not a coe-mj checkpoint")
    if ckpt.get("format") != FORMAT:
        raise ConfigError(f"checkpoint {str(file)!r} has format {ckpt.get('format')!r}; this coe-mj reads "
                          f"format {FORMAT}")
    missing = [k for k in keys if k not in ckpt]
    extra = sorted(k for k in ckpt if k not in allowed)
    if missing or extra:
        what = [f"missing key(s) {missing}"] if missing else []
        what += [f"unexpected key(s) {extra}"] if extra else []
        raise ConfigError(f"checkpoint {str(file)!r}: {'; '.join(what)} (a coe-mj checkpoint holds "
                          f"{', '.join(allowed)})")
    return ckpt


def upgrade_checkpoint(path: Path) -> Path:
    """Rewrite a checkpoint made before format 2 as format 2. It unpickles the old file, which runs any
    code a crafted file carries: only for files you made yourself (the CLI asks for ``--trusted``)."""
    file = checkpoint_path(path)
    try:
        load_checkpoint(file)
        raise ConfigError(f"checkpoint {str(file)!r} is already format {FORMAT}")
    except ConfigError as e:
        if "before checkpoint format" not in str(e):
            raise
    try:
        old = torch.load(file, map_location="cpu", weights_only=False)
    except Exception as e:
        raise ConfigError(f"checkpoint {str(file)!r} cannot be read: {e}") from None
    missing = [k for k in TRAINING_KEYS[1:] if k not in old]
    if missing:
        raise ConfigError(f"checkpoint {str(file)!r} lacks {missing}: not a coe-mj training checkpoint")
    new = {"config": plain(old["config"]), "progress": plain(old["progress"]), "agent": old["agent"],
           "replay": arrays_to_tensors(old["replay"]), "rng": plain(old["rng"]),
           "torch_rng": old["torch_rng"]}
    write_checkpoint(file, new)
    load_checkpoint(file)  # what was written reads back as data
    return file


def _shape(x: Any) -> list[int] | None:
    return list(x.shape) if isinstance(x, torch.Tensor) else None


def check_agent_state(agent, state: dict[str, Any]) -> None:
    """``state`` fits ``agent``: the same modules, each tensor of the same shape (optimisers included)."""
    if not isinstance(state, dict):
        raise ConfigError(f"the checkpoint's agent is a {type(state).__name__}, not a dict of modules")
    modules = agent.modules()
    own = agent.state_dict()
    differ = key_difference(own, state)
    if differ:
        raise ConfigError(f"the checkpoint's agent does not fit {agent.name}: {differ} (a checkpoint of "
                          f"another algorithm?)")
    for name, module in modules.items():
        saved, mine = state[name], own[name]
        if isinstance(module, torch.nn.Module):
            _same_tensors(name, saved, mine)
        elif isinstance(module, torch.optim.Optimizer):
            _same_optimiser(name, saved, module)


def _same_tensors(name: str, saved: Any, mine: dict[str, torch.Tensor]) -> None:
    if not isinstance(saved, dict):
        raise ConfigError(f"the checkpoint's {name} is a {type(saved).__name__}, not a state dict")
    differ = key_difference(mine, saved, shown=3)
    if differ:
        raise ConfigError(f"the checkpoint's {name} has other layers than this config's network: {differ} "
                          f"(another network depth?)")
    for key, t in mine.items():
        if _shape(saved[key]) != list(t.shape):
            raise ConfigError(f"the checkpoint's {name}.{key} has shape {_shape(saved[key])}, this config's "
                              f"network {list(t.shape)} (another network size or env?)")


def _same_optimiser(name: str, saved: Any, opt: torch.optim.Optimizer) -> None:
    params = [p for g in opt.param_groups for p in g["params"]]
    groups = saved.get("param_groups") if isinstance(saved, dict) else None
    if not isinstance(groups, list) or not isinstance(saved.get("state"), dict):
        raise ConfigError(f"the checkpoint's {name} is not an optimiser state")
    n = sum(len(g.get("params", [])) for g in groups)
    if n != len(params):
        raise ConfigError(f"the checkpoint's {name} optimises {n} tensors, this config's {len(params)}")
    for i, s in saved["state"].items():
        if not isinstance(i, int) or not 0 <= i < len(params) or not isinstance(s, dict):
            raise ConfigError(f"the checkpoint's {name} has state for parameter {i!r} of {len(params)}")
        for k in ("exp_avg", "exp_avg_sq"):
            if k in s and _shape(s[k]) != list(params[i].shape):
                raise ConfigError(f"the checkpoint's {name} state {i}.{k} has shape {_shape(s[k])}, the "
                                  f"parameter {list(params[i].shape)}")


def check_replay_state(buffer, state: dict[str, Any]) -> None:
    """``state`` fits ``buffer``: the same fields, row widths and dtypes, no more rows than it holds."""
    want = {"ptr", "size", "terminal", "episode", "step", *buffer.data}
    if not isinstance(state, dict) or set(state) != want:
        got = sorted(state) if isinstance(state, dict) else type(state).__name__
        raise ConfigError(f"the checkpoint's replay buffer holds {got}, expected {sorted(want)}")
    n, ptr = state["size"], state["ptr"]
    if not (isinstance(n, int) and isinstance(ptr, int) and 0 <= n <= buffer.capacity
            and 0 <= ptr < buffer.capacity):
        raise ConfigError(f"the checkpoint's replay buffer has size {n!r}, ptr {ptr!r}; this config's holds "
                          f"{buffer.capacity} rows")
    mine = {"terminal": buffer.terminal, "episode": buffer.episode, "step": buffer.step, **buffer.data}
    for k, arr in mine.items():
        v = state[k]
        if not isinstance(v, torch.Tensor) or list(v.shape) != [n, *arr.shape[1:]] \
                or v.numpy().dtype != arr.dtype:
            got = f"{_shape(v)} {v.dtype}" if isinstance(v, torch.Tensor) else type(v).__name__
            raise ConfigError(f"the checkpoint's replay field {k!r} is {got}, expected "
                              f"{[n, *arr.shape[1:]]} {arr.dtype} (another env?)")


def check_config(ckpt_config: dict[str, Any], folder_config: dict[str, Any], where: str) -> None:
    """The checkpoint was written by the run folder's config, both read as this code reads configs
    (:func:`coe_mj.training.config.config_differences`; a resume may extend ``epochs`` or move to another
    ``device``)."""
    from coe_mj.training.config import config_differences, normalised

    ckpt_config, folder_config = normalised(ckpt_config), normalised(folder_config)
    diff = config_differences(ckpt_config, folder_config, free=("epochs", "device"))
    if diff:
        shown = ", ".join(f"{k} ({ckpt_config.get(k)!r} in the checkpoint, {folder_config.get(k)!r} in "
                          f"config.json)" for k in diff[:3])
        raise ConfigError(f"{where}: the checkpoint was not written by this run's config: {shown}"
                          + (f" and {len(diff) - 3} more" if len(diff) > 3 else ""))


def agent_from_checkpoint(path: Path, adapter=None, device: str = "cpu"):
    """The trained agent of a run folder (or checkpoint file) and its config; ``adapter`` defaults to
    the run's env's."""
    return agent_from_state(load_checkpoint(path, keys=POLICY_KEYS), path, adapter, device)


def agent_from_state(ckpt: dict[str, Any], path: Path, adapter=None, device: str = "cpu"):
    """:func:`agent_from_checkpoint` on a checkpoint already read from ``path`` (by
    :func:`load_checkpoint`), for a caller that needs more of it than the agent."""
    from agents import make_agent
    from coe_mj.training.config import TrainConfig
    from envs.adapter import make_adapter

    if not isinstance(ckpt["config"], dict):
        raise ConfigError(f"checkpoint {str(path)!r}: its config is not a dict")
    cfg = TrainConfig.from_dict({**ckpt["config"], "device": device})
    if adapter is None:
        adapter = make_adapter(cfg.env, cfg.env_kwargs)
    elif cfg.env != adapter.env_id:
        raise ConfigError(f"checkpoint was trained on {cfg.env!r}, not {adapter.env_id!r}")
    agent = make_agent(cfg, adapter)
    check_agent_state(agent, ckpt["agent"])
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
    try:
        config = json.loads(file.read_text())["config"]
    except (ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"{str(file)!r} is not a run's config.json (truncated or corrupt?): "
                          f"{type(e).__name__}: {e}") from None
    if not isinstance(config, dict):
        raise ConfigError(f"{str(file)!r}: its config is a {type(config).__name__}, not a dict")
    return config


def read_metrics(run_dir: Path) -> list[dict[str, Any]]:
    """``run_dir/metrics.jsonl``, every line a JSON object, or a one-line error naming the bad line."""
    file = Path(run_dir) / "metrics.jsonl"
    if not file.is_file():
        return []
    rows = []
    for i, line in enumerate(file.read_text().splitlines(), 1):
        try:
            row = json.loads(line)
        except ValueError:
            raise ConfigError(f"{str(file)!r} line {i} is not JSON (truncated or corrupt?); "
                              f"nothing was overwritten") from None
        if not isinstance(row, dict) or "epoch" not in row:
            raise ConfigError(f"{str(file)!r} line {i} is not an epoch's metrics")
        rows.append(row)
    return rows

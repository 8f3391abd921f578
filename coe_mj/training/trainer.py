"""The one training loop every agent shares: explore, collect, update, evaluate, log, checkpoint.

The protocol of paper §6.2: ``exploration_steps`` env steps with the untrained policy fill the replay
buffer; then each epoch collects ``steps_per_epoch`` env steps with the exploring policy while
``updates_per_epoch`` gradient updates are spread evenly over them. The paper's metric is the success
rate of the epoch's episodes; a run is *solved* at the first epoch in which every episode succeeded.

Choices the paper leaves open, made explicit:

* ``num_envs`` episodes run side by side; every epoch (and the exploration phase) starts fresh
  episodes seeded from ``(seed, epoch)``. Episodes still running when an epoch's steps are done are
  cut: their transitions stay in the buffer, and they count in no epoch's success rate. Because an
  epoch's start depends only on ``(seed, epoch)``, a checkpoint needs no env state.
* Besides the epoch's own episodes, each epoch is evaluated on a fixed set of ``eval_episodes``
  start-goal pairs (the same for every run and algorithm) with the deterministic policy.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents import agent_class, make_agent, samplers
from agents.replay import ReplayBuffer
from coe_base.errors import ConfigError, WriteError
from coe_mj.artifacts import (
    atomic_write_bytes,
    atomic_write_json,
    available_memory,
    folder_lock,
    provenance,
    writing,
)
from coe_mj.training.actor_average import actor_average
from coe_mj.training.behaviour import behaviour
from coe_mj.training.checkpoint import (
    CHECKPOINT,
    arrays_to_tensors,
    check_agent_state,
    check_config,
    check_replay_state,
    load_checkpoint,
    plain,
    read_metrics,
    save_checkpoint,
    tensors_to_arrays,
)
from coe_mj.training.config import TrainConfig
from coe_mj.training.stall import escaping_policy
from coe_mj.training.values import ValueProbe, success_by_distance
from envs.adapter import make_adapter

EVAL_SEED = 1_000_003


def evaluate_fixed_set(adapter, batch, act) -> float:
    """Success rate of ``act(states, goals) -> actions`` on the fixed evaluation set: slot ``i`` of
    ``batch`` reset with seed ``EVAL_SEED + i``, the first episode of each slot. Any policy (ours or a
    baseline's) is scored on the same start-goal pairs and noise."""
    return float(run_fixed_set(adapter, batch, act)[0].mean())


def run_fixed_set(adapter, batch, act, observe=None, seed: int = EVAL_SEED,
                  pairs: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The episodes of :func:`evaluate_fixed_set`: per slot its success, start state and goal.
    ``observe(t, obs, live, ended)``, if given, sees every step ``t``: the observation each slot reached
    (before an auto-reset), the slots still in their first episode, and those whose episode ends now.
    ``seed``: slot ``i`` resets with ``seed + i``; another value than ``EVAL_SEED`` draws a held-out
    set of pairs. ``pairs``: ``(starts, goals)`` placed in the slots after the reset instead of the
    env's own draw (a batch with ``place``: the around-the-wall set of :mod:`envs.pair_sets`)."""
    obs = batch.reset(seed=seed)
    if pairs is not None:
        obs = batch.place(*pairs)
    starts, goals = adapter.state(obs), adapter.goal(obs)
    n = batch.num_envs
    live, success = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
    for t in range(adapter.max_episode_steps):
        obs, _, term, trunc, info = batch.step(act(adapter.state(obs), adapter.goal(obs)))
        if observe is not None:
            observe(t, info["final_observation"], live, live & (term | trunc))
        success |= live & term
        live &= ~(term | trunc)
        if not live.any():
            break
    return success, starts, goals


def fixed_set_metrics(adapter, batch, act, edges: tuple[int, ...] | None,
                      truth: tuple[np.ndarray, np.ndarray] | None = None,
                      per_pair: bool = False, seed: int = EVAL_SEED,
                      pairs: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[dict[str, Any], tuple]:
    """The numbers every run logs of the fixed evaluation set (:func:`run_fixed_set`), for any policy
    ``act(states, goals)``: ``eval_success_rate``, ``eval_mean_steps_success`` (mean episode length of
    the successes, None without one) and, with the true-distance bucket ``edges``, the success by true
    distance (``eval_success_by_distance``) and, where some pairs must go around a wall, on those
    (``eval_success_detour``, ``eval_detour_pairs``). ``truth``: the pairs' (true steps, detour) from an
    earlier call on the same set, returned for the next. ``per_pair``: also each pair's success, in slot
    order (``eval_success_per_pair``) and, with ``edges``, its true steps and whether it must go around
    a wall (``eval_pair_true_steps``, ``eval_pair_detour``). ``seed``, ``pairs``: :func:`run_fixed_set`'s."""
    lengths = np.zeros(batch.num_envs, dtype=np.int64)

    def observe(t: int, obs, live: np.ndarray, ended: np.ndarray) -> None:
        lengths[ended] = t + 1

    success, starts, goals = run_fixed_set(adapter, batch, act, observe, seed, pairs)
    mean_steps = float(lengths[success].mean()) if success.any() else None
    out: dict[str, Any] = {"eval_success_rate": float(success.mean()), "eval_mean_steps_success": mean_steps}
    if edges is not None:
        if truth is None:
            truth = (adapter.true_steps(starts, goals), adapter.detour(starts, goals))
        steps, detour = truth
        out["eval_success_by_distance"] = success_by_distance(success, steps, edges)
        if detour.any():
            out["eval_success_detour"] = float(success[detour].mean())
            out["eval_detour_pairs"] = int(detour.sum())
    if per_pair:
        out["eval_success_per_pair"] = success.astype(int).tolist()
        if truth is not None:
            out["eval_pair_true_steps"] = np.asarray(truth[0]).astype(int).tolist()
            out["eval_pair_detour"] = np.asarray(truth[1]).astype(bool).tolist()
    return out, truth


def detour_set(adapter, n: int):
    """The batch and pairs of the around-the-wall set (:mod:`envs.pair_sets`) where the env is a maze
    whose batch can place pairs and ``n`` > 0; else None."""
    if not n or adapter.free_cells is None:
        return None
    from envs.pair_sets import detour_pairs

    envs = adapter.make_batch(n)
    if not hasattr(envs, "place"):  # a serial batch of gymnasium envs (other PointMaze kwargs)
        envs.close()
        return None
    return envs, detour_pairs(adapter, n)


def check_memory(cfg: TrainConfig, adapter) -> None:
    """Refuse, before allocating, a config whose replay buffer and networks do not fit in memory: the
    buffer's arrays, and per hidden layer hidden² weights held five times (the network, its target,
    its gradient and Adam's two moments)."""
    replay = ReplayBuffer.nbytes(cfg.replay_capacity, adapter.state_dim, adapter.action_dim, adapter.goal_dim)
    layers = network_layers(cfg)
    nets = 5 * 4 * cfg.net.hidden ** 2 * layers
    need, have = replay + nets, available_memory()
    if need > 0.8 * have:
        raise ConfigError(f"replay_capacity={cfg.replay_capacity:,} and hidden={cfg.net.hidden:,} need about "
                          f"{need / 2**30:.3g} GiB (replay {replay / 2**30:.3g}, networks "
                          f"{nets / 2**30:.3g}); this machine has {have / 2**30:.3g} GiB available")


def network_layers(cfg: TrainConfig) -> int:
    """Hidden layers of width ``hidden`` the agent builds: its class's ``network_layers(cfg)``, else the
    actor's and the critic's."""
    count = getattr(agent_class(cfg.algo), "network_layers", None)
    return int(count(cfg)) if callable(count) else cfg.net.actor_layers + cfg.net.critic_layers


def tensorboard_writer(run_dir: Path, purge_step: int):
    """A ``SummaryWriter`` on ``run_dir``; ``purge_step`` hides events a killed attempt wrote past the
    checkpoint it resumes from (x-axis: env steps)."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(log_dir=str(run_dir), purge_step=purge_step)


def tensorboard_scalars(row: dict[str, Any]) -> dict[str, float]:
    """The TensorBoard tags of one epoch's metrics row: every number (``train/…``), the value error and
    over-bound fraction per distance bucket (``values/…``), evaluation success by distance (``eval/…``)."""
    out: dict[str, float] = {}
    for k, v in row.items():
        if isinstance(v, bool) or k in ("epoch", "env_steps"):
            continue
        if isinstance(v, (int, float)):
            group = "eval" if k.startswith("eval_") or k == "success_rate" else "train"
            out[f"{group}/{k}"] = float(v)
    for b in row.get("values", []):
        name = f"{b['distance_low']}-{b['distance_high']}"
        for key in ("mean_abs_error_steps", "mean_error_steps", "over_bound_fraction"):
            if b.get(key) is not None:
                out[f"values/{key}/{name}"] = float(b[key])
    for b in row.get("eval_success_by_distance", []):
        if b.get("success_rate") is not None:
            name = f"{b['distance_low']}-{b['distance_high']}"
            out[f"eval/success_by_distance/{name}"] = float(b["success_rate"])
    return out


def epoch_seed(seed: int, epoch: int) -> int:
    return int(np.random.SeedSequence([seed, epoch]).generate_state(1)[0])


@dataclass
class Progress:
    """What a checkpoint stores besides the agent and the buffer."""

    epoch: int = -1
    env_steps: int = 0
    updates: int = 0
    next_episode: int = 0
    update_budget: float = 0.0
    metrics: list[dict[str, Any]] = field(default_factory=list)


class Trainer:
    """Runs one configuration in ``run_dir``; :meth:`run` trains up to ``cfg.epochs``."""

    def __init__(self, cfg: TrainConfig, run_dir: Path, progress_bar: bool = False):
        self.cfg = cfg.validate()
        self.run_dir = Path(run_dir)
        self.progress_bar = progress_bar
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.adapter = make_adapter(cfg.env, cfg.env_kwargs)
        check_memory(cfg, self.adapter)
        self.agent = make_agent(cfg, self.adapter)
        self.batch_parts = samplers.parts_of(self.agent)
        a = self.adapter
        self.buffer = ReplayBuffer(cfg.replay_capacity, a.state_dim, a.action_dim, a.goal_dim,
                                   track_episodes=samplers.needs_episodes(self.batch_parts, cfg.her))
        self.envs = a.make_batch(cfg.num_envs)
        self.eval_envs = a.make_batch(cfg.eval_episodes)
        self.state = Progress()
        self._bar = None
        self._tb = None
        self.probe = ValueProbe.for_adapter(a) if cfg.value_diagnostics else None
        self._eval_truth: tuple[np.ndarray, np.ndarray] | None = None
        self.detour_set = detour_set(a, cfg.detour_set_pairs)
        self._detour_truth: tuple[np.ndarray, np.ndarray] | None = None
        self.planner = make_planner(cfg, self.agent) if cfg.planning.planner != "none" else None
        self.average = actor_average(self.agent, cfg.experimental.eval_actor_average_updates)
        #: the epoch of the checkpoint in the run folder (0: exploration done; None: none yet)
        self.saved_epoch: int | None = None

    # ---- checkpoints ------------------------------------------------------------------------------
    def save(self) -> None:
        """The checkpoint of the progress so far (replaced atomically); :attr:`saved_epoch` then says
        which epoch the run folder keeps."""
        # data only (coe_mj.training.checkpoint): arrays as tensors, the rest plain
        save_checkpoint(self.run_dir, {
            "config": plain(self.cfg.to_dict()), "progress": plain(self.state.__dict__),
            "agent": self.agent.state_dict(), "replay": arrays_to_tensors(self.buffer.state_dict()),
            "rng": plain(self.rng.bit_generator.state), "torch_rng": torch.get_rng_state(),
            **({} if self.average is None else {"actor_average": self.average.state_dict()}),
        })
        self.saved_epoch = self.state.epoch

    def restore(self) -> None:
        """Continue from the run folder's checkpoint. Everything is checked before anything changes: a
        checkpoint that is not this run's, or does not fit its networks and buffer, or a damaged
        metrics.jsonl, is a :class:`ConfigError` and the run folder is left as it was."""
        where = str(self.run_dir)
        ckpt = load_checkpoint(self.run_dir)
        if not isinstance(ckpt["config"], dict):
            raise ConfigError(f"{where}: the checkpoint's config is not a dict")
        check_config(ckpt["config"], self.cfg.to_dict(), where)
        check_agent_state(self.agent, ckpt["agent"])
        check_replay_state(self.buffer, ckpt["replay"])
        read_metrics(self.run_dir)
        try:
            state = Progress(**ckpt["progress"])
            rng = np.random.default_rng()
            rng.bit_generator.state = ckpt["rng"]
            if not isinstance(ckpt["torch_rng"], torch.Tensor) or ckpt["torch_rng"].dtype != torch.uint8:
                raise TypeError("torch_rng is not a byte tensor")
        except (TypeError, ValueError, KeyError) as e:
            raise ConfigError(f"{where}: the checkpoint's progress or RNG state is damaged: {e}") from None
        if len(state.metrics) != state.epoch:
            raise ConfigError(f"{where}: the checkpoint is at epoch {state.epoch} but holds "
                              f"{len(state.metrics)} epochs of metrics")
        self.state = state
        self.saved_epoch = state.epoch
        self.agent.load_state_dict(ckpt["agent"])
        if self.average is not None:  # a checkpoint without one (made without it): from the actor now
            self.average.load_state_dict(ckpt.get("actor_average", self.agent.actor.state_dict()))
        self.buffer.load_state_dict(tensors_to_arrays(ckpt["replay"]))
        self.rng.bit_generator.state = ckpt["rng"]
        torch.set_rng_state(ckpt["torch_rng"])

    # ---- the loop ---------------------------------------------------------------------------------
    def run(self, stop_after: int | None = None) -> dict[str, Any]:
        """Train to ``cfg.epochs`` (or only ``stop_after`` more epochs, for tests of resuming), holding the
        run folder's lock (:func:`~coe_mj.artifacts.folder_lock`: a second writer is refused). A write the
        disk refuses ends the run with a :class:`WriteError` that says which epoch the folder keeps."""
        cfg = self.cfg
        with folder_lock(self.run_dir, f"coe-mj training {cfg.algo} on {cfg.env}, seed {cfg.seed}"):
            try:
                return self._run(stop_after)
            except WriteError as e:
                kept = ("no epoch yet: the run starts again" if self.saved_epoch is None else
                        f"epoch {self.saved_epoch}, its checkpoint and metrics.jsonl agree on it")
                raise WriteError(e.errno, f"{e}; {str(self.run_dir)!r} keeps {kept}; free space (or fix the "
                                          f"folder's permissions) and resume with `coe-mj train --resume "
                                          f"{self.run_dir}`") from None

    def _run(self, stop_after: int | None) -> dict[str, Any]:
        from tqdm import tqdm

        cfg = self.cfg
        atomic_write_json(self.run_dir / "config.json", {"config": cfg.to_dict(), **provenance()})
        if self.state.metrics:  # a resumed run: metrics.jsonl as its checkpoint has it
            self.write_metrics(only_if_changed=True)
        total = cfg.exploration_steps + cfg.epochs * cfg.steps_per_epoch
        self._bar = tqdm(total=total, initial=min(self.state.env_steps, total), unit="step",
                         desc=f"{cfg.algo} {cfg.env.split('/')[-1]}", disable=not self.progress_bar,
                         dynamic_ncols=True)
        if cfg.tensorboard:
            with writing(self.run_dir / "events.out.tfevents.*"):
                self._tb = tensorboard_writer(self.run_dir, purge_step=self.state.env_steps + 1)
        try:
            if self.state.epoch < 0:
                self.collect(cfg.exploration_steps, epoch=0, learn=False)
                self.state.epoch = 0
                self.save()
            done = 0
            while self.state.epoch < cfg.epochs and (stop_after is None or done < stop_after):
                if cfg.stop_when_solved and any(m["solved"] for m in self.state.metrics):
                    break
                self.train_epoch(self.state.epoch + 1)
                done += 1
        except BaseException:
            self._bar.close()
            self.close_tensorboard(quiet=True)  # the first error is the one to report
            raise
        self._bar.close()
        self.close_tensorboard()
        return self.finish()

    def close_tensorboard(self, quiet: bool = False) -> None:
        """Close the event file; a refused write is a :class:`WriteError` (ignored when ``quiet``)."""
        tb, self._tb = self._tb, None
        if tb is None:
            return
        try:
            with writing(self.run_dir / "events.out.tfevents.*"):
                tb.close()
        except WriteError:
            if not quiet:
                raise

    def train_epoch(self, epoch: int) -> dict[str, Any]:
        t0 = time.perf_counter()
        steps0, updates0 = self.state.env_steps, self.state.updates
        stats = self.collect(self.cfg.steps_per_epoch, epoch=epoch, learn=True)
        eval_rate, diagnostics = self.evaluate_detail(epoch)
        wall = time.perf_counter() - t0
        row = {
            "epoch": epoch, "env_steps": self.state.env_steps, "updates": self.state.updates,
            "episodes": stats["episodes"], "success_rate": stats["success_rate"],
            "eval_success_rate": eval_rate, "solved": stats["episodes"] > 0 and stats["success_rate"] == 1.0,
            **stats["losses"], **stats["behaviour"],
            **diagnostics, "wall_seconds": wall,
            "steps_per_second": (self.state.env_steps - steps0) / wall,
            "updates_per_second": (self.state.updates - updates0) / wall,
        }
        self.state.metrics.append(row)
        if self._tb is not None:  # TensorBoard's event file (its writer thread raises on the next call)
            with writing(self.run_dir / "events.out.tfevents.*"):
                for tag, value in tensorboard_scalars(row).items():
                    self._tb.add_scalar(tag, value, global_step=row["env_steps"])
                self._tb.flush()
        self.state.epoch = epoch
        self.save()
        self.write_metrics()
        return row

    def write_metrics(self, only_if_changed: bool = False) -> None:
        """``metrics.jsonl`` from the progress, one line per epoch. Written after the epoch's checkpoint
        (and, where it lags, when a run resumes), so it never runs ahead of the checkpoint; TensorBoard's
        events, written before it, are purged back to the checkpoint when a run resumes."""
        data = "".join(json.dumps(m) + "\n" for m in self.state.metrics).encode()
        file = self.run_dir / "metrics.jsonl"
        if only_if_changed and file.is_file() and file.read_bytes() == data:
            return
        atomic_write_bytes(file, data)

    def collect(self, n_steps: int, epoch: int, learn: bool) -> dict[str, Any]:
        """``n_steps`` env steps from fresh episodes seeded by ``(seed, epoch)``, updating as we go."""
        cfg, a, st = self.cfg, self.adapter, self.state
        obs = self.envs.reset(seed=epoch_seed(cfg.seed, epoch))
        n = cfg.num_envs
        episode = st.next_episode + np.arange(n)
        st.next_episode += n
        t = np.zeros(n, dtype=np.int64)
        per_step = cfg.updates_per_epoch * n / cfg.steps_per_epoch if learn else 0.0
        successes, episodes = 0, 0
        losses: dict[str, list[float]] = {}
        policy = behaviour(self, n, learn)
        for _ in range(n_steps // n):
            s, g = a.state(obs), a.goal(obs)
            action = policy(obs, s, g)
            obs, _, term, trunc, info = self.envs.step(action)
            final = info["final_observation"]
            self.buffer.add(s, action, a.state(final), g, a.achieved(final), term, episode, t)
            t += 1
            done = term | trunc
            k = int(done.sum())
            successes += int(term.sum())
            episodes += k
            if k:
                episode[done] = st.next_episode + np.arange(k)
                st.next_episode += k
                t[done] = 0
                policy.restart(done)
            st.env_steps += n
            st.update_budget += per_step
            while st.update_budget >= 1.0:
                st.update_budget -= 1.0
                for key, v in self.update().items():
                    losses.setdefault(key, []).append(v)
            self._bar.update(n)
            if episodes:
                self._bar.set_postfix(success=f"{successes / episodes:.2f}", refresh=False)
        return {"episodes": episodes, "success_rate": successes / episodes if episodes else 0.0,
                "losses": {k: float(np.mean(v)) for k, v in losses.items()},
                "behaviour": policy.stats(n_steps)}

    def sample(self) -> dict[str, torch.Tensor]:
        """A batch for one update: uniform rows, HER's relabelled goals and the parts the agent
        declares (:mod:`agents.samplers`)."""
        cfg = self.cfg
        return samplers.sample(self.buffer, self.batch_parts, cfg.batch_size, cfg.her, cfg.her_k, cfg.gamma,
                               self.rng, self.adapter.success, self.agent.device)

    def update(self) -> dict[str, float]:
        if self.state.updates == 0:
            self.agent.prepare(self.sample)
        self.state.updates += 1
        losses = self.agent.update(self.sample())
        if self.average is not None:
            self.average.update()
        return losses

    def evaluate(self) -> float:
        """Success rate of the deterministic policy on the fixed evaluation pairs (no diagnostics)."""
        return evaluate_fixed_set(self.adapter, self.eval_envs, self.agent.act)

    def evaluate_detail(self, epoch: int | None = None) -> tuple[float, dict[str, Any]]:
        """:meth:`evaluate`'s success rate and the rest of :func:`fixed_set_metrics` (the mean steps of
        the successes; with ``value_diagnostics`` the success by true distance and around walls), with
        the value error by distance on the probe set (``values``) first. With a planner, the same pairs
        through it too, at epochs that are multiples of ``planner_eval_every``, the last one and when
        ``epoch`` is None."""
        edges = None if self.probe is None else self.probe.edges
        t0 = time.perf_counter()
        out, self._eval_truth = fixed_set_metrics(self.adapter, self.eval_envs, self.agent.act, edges,
                                                  self._eval_truth)
        rate = out.pop("eval_success_rate")
        if self.detour_set is not None:
            out.update(self.evaluate_detour_set(edges))
        if self.cfg.experimental.eval_stall_escape_steps:
            out.update(self.evaluate_escapes(edges))
        if self.average is not None:
            out.update(self.evaluate_average(edges))
        every = self.cfg.planning.planner_eval_every
        planned_now = epoch is None or epoch % every == 0 or epoch == self.cfg.epochs
        if self.planner is not None and planned_now:  # the same pairs, the actor pursuing the waypoints
            actor_seconds = time.perf_counter() - t0
            self.refresh_planner(self.state.env_steps)
            t1 = time.perf_counter()
            planned, _ = fixed_set_metrics(self.adapter, self.eval_envs, self.planner.policy(self.agent.act),
                                           edges, self._eval_truth)
            out.update({k.replace("eval_", "eval_planner_", 1): v for k, v in planned.items()})
            out.update(self.planner.cost(), eval_seconds_actor=actor_seconds,
                       eval_seconds_planner=time.perf_counter() - t1)
        if self.probe is not None:
            out = {"values": self.probe.report(self.agent, self.adapter), **out}
        return rate, out

    def evaluate_detour_set(self, edges: tuple[int, ...] | None, act=None) -> dict[str, Any]:
        """The around-the-wall set (:func:`envs.pair_sets.detour_pairs`, ``detour_set_pairs`` pairs)
        for ``act`` (default: the agent's): its success rate as ``eval_detour_set_success_rate`` and the
        rest of :func:`fixed_set_metrics` as ``eval_detour_set_*``. Deterministic and drawing no random
        numbers of the run's."""
        envs, pairs = self.detour_set
        out, self._detour_truth = fixed_set_metrics(self.adapter, envs, act or self.agent.act, edges,
                                                    self._detour_truth, pairs=pairs)
        return {k.replace("eval_", "eval_detour_set_", 1): v for k, v in out.items()
                if k not in ("eval_success_detour", "eval_detour_pairs")}

    def evaluate_average(self, edges: tuple[int, ...] | None) -> dict[str, Any]:
        """The fixed set and the around-the-wall set once more with the averaged actor
        (``eval_actor_average_updates``, :mod:`coe_mj.training.actor_average`), as ``eval_average_*``
        (``eval_average_success_rate``, ``eval_average_detour_set_success_rate``, ...)."""
        out, _ = fixed_set_metrics(self.adapter, self.eval_envs, self.average.act, edges, self._eval_truth)
        if self.detour_set is not None:
            out.update(self.evaluate_detour_set(edges, self.average.act))
        return {k.replace("eval_", "eval_average_", 1): v for k, v in out.items()}

    def evaluate_escapes(self, edges: tuple[int, ...] | None) -> dict[str, Any]:
        """The fixed set once more with act-time stall escapes (``eval_stall_escape_steps``): the
        :func:`fixed_set_metrics` keys as ``eval_escape_*`` and the mean escapes begun per episode. The
        escapes draw from a generator of their own, seeded by the run's seed and env steps, so the
        training run is exactly as it is without them."""
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, self.state.env_steps, 11])
        x = cfg.experimental
        act = escaping_policy(self.agent.act, self.adapter, self.eval_envs.num_envs,
                              x.eval_stall_escape_steps, rng, x.stall_window, x.stall_distance,
                              x.stall_escape_action)
        escaped, _ = fixed_set_metrics(self.adapter, self.eval_envs, act, edges, self._eval_truth)
        out = {k.replace("eval_", "eval_escape_", 1): v for k, v in escaped.items()}
        out["eval_escapes_per_episode"] = float(act.escapes_begun.mean())
        return out

    def refresh_planner(self, env_steps: int, planner=None, draw: int = 0) -> None:
        """New landmarks from the buffer for ``planner`` (default: the run's), drawn with their own
        generator (seeded by the run's seed, the env steps and, past draw 0, ``draw``), so an
        evaluation-only planner leaves the training run exactly as it is, and draw 0 on a checkpoint
        is the draw its run evaluated with."""
        draw_landmarks(planner or self.planner, self.buffer.data, len(self.buffer), self.cfg.seed, env_steps,
                       draw)

    def finish(self) -> dict[str, Any]:
        m = self.state.metrics
        solved = next((r["epoch"] for r in m if r["solved"]), None)
        summary = {
            "algo": self.cfg.algo, "env": self.cfg.env, "preset": self.cfg.preset, "seed": self.cfg.seed,
            "epochs_run": self.state.epoch, "solved_epoch": solved,
            "final_success_rate": m[-1]["success_rate"] if m else None,
            "final_eval_success_rate": m[-1]["eval_success_rate"] if m else None,
            "env_steps": self.state.env_steps, "updates": self.state.updates,
            "wall_seconds": float(sum(r["wall_seconds"] for r in m)),
        }
        if self.average is not None:
            self.average.save_policy(self.run_dir, self.cfg.to_dict())
            summary["final_eval_average_success_rate"] = m[-1].get("eval_average_success_rate") if m else None
        atomic_write_json(self.run_dir / "summary.json", summary)
        if m:
            from coe_mj.training.plots import plot_learning_curve

            plot_learning_curve(m, self.run_dir / "learning_curve.png",
                                title=f"{self.cfg.algo} on {self.cfg.env} (seed {self.cfg.seed})")
        return summary


def draw_landmarks(planner, replay: dict[str, Any], size: int, seed: int, env_steps: int,
                   draw: int = 0) -> None:
    """Refresh ``planner`` from the first ``size`` transitions of replay arrays (``next_state``,
    ``next_achieved``), the landmarks drawn by a generator of the run's ``seed``, the env steps and, past
    draw 0, ``draw``: what a run's evaluation at ``env_steps`` drew, and what ``coe-mj evaluate --planner``
    draws on its checkpoint."""
    rng = np.random.default_rng([seed, env_steps, 7] + ([draw] if draw else []))
    planner.refresh(np.asarray(replay["next_state"][:size]), np.asarray(replay["next_achieved"][:size]), rng)


def make_planner(cfg: TrainConfig, agent):
    """The landmark planner (:mod:`agents.planner`) on the agent's target value ``v_t`` (DDPG, COE-DDPG,
    DQN and their kin) or, for an agent without one, its ``value``."""
    from agents.planner import LandmarkPlanner

    p = cfg.planning
    if hasattr(agent, "v_t"):
        fn = agent.v_t
    elif callable(getattr(agent, "value", None)):
        def fn(s: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
            return torch.as_tensor(agent.value(s.cpu().numpy(), g.cpu().numpy()))
    else:
        raise ConfigError(f"planner={p.planner!r} plans with the agent's values, and {cfg.algo} has "
                          f"neither v_t nor value")
    return LandmarkPlanner(fn, cfg.gamma, p.planner_landmarks, p.planner_max_steps, p.planner_selection,
                           p.planner_tolerance, device=getattr(agent, "device", "cpu"),
                           replan=p.planner_replan)


def train(cfg: TrainConfig, run_dir: Path, resume: bool = False, progress_bar: bool = False,
          stop_after: int | None = None) -> dict[str, Any]:
    """Train ``cfg`` into ``run_dir``; ``resume=True`` continues from its checkpoint."""
    run_dir = Path(run_dir)
    blocked = next((p for p in (run_dir, *run_dir.parents) if p.exists() and not p.is_dir()), None)
    if blocked is not None:
        raise ConfigError(f"cannot make the run folder {str(run_dir)!r}: {str(blocked)!r} is a file, not a "
                          f"folder")
    has_ckpt = (run_dir / CHECKPOINT).is_file()
    if resume and not has_ckpt:
        raise ConfigError(f"cannot resume: no {CHECKPOINT} in {str(run_dir)!r}")
    if not resume and has_ckpt:
        raise ConfigError(f"{str(run_dir)!r} already holds a run; resume it with --resume {run_dir} "
                          f"or choose another --out")
    trainer = Trainer(cfg, run_dir, progress_bar=progress_bar)
    if resume:
        trainer.restore()
    return trainer.run(stop_after=stop_after)

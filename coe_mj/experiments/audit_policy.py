"""Does the policy head the right way, and does its critic rank actions by how far they get?

The value diagnostics (``coe-mj values``) measure the *level* of a critic: ``log_γ Q`` against the true
number of steps. A deterministic policy only needs the critic's *ranking* of actions to be right, and
in PointMaze_Large the agent with the most accurate values was not the one that succeeded most. This
audit measures the ranking and the heading on PointMaze. For a finished run it restores the checkpoint
and, on the env's fixed value-probe pairs (:class:`coe_mj.training.values.ValueProbe`, starts at rest), scores
each action by the **progress** it makes: hold it for ``hold`` env steps from the start in the maze's
own physics, and take how much shorter the shortest free path to the goal has become
(:meth:`envs.adapter.StateGoalAdapter.path_length`, the geodesic through the maze). That counts walls
(a push into a wall makes none) and the ball's per-axis speed limit (a diagonal push goes further).
The candidates are ``directions`` full-force actions at equal angles on the boundary of the action box.

* ``actor_progress``: the policy's own action ``π(s, g)``, its progress over the best candidate's
  (1: as good as the best direction; negative: it moves away from the goal);
* ``critic_argmax_progress``: the same for the critic's best candidate, ``argmax_k Q(s, a_k, g)``;
* ``critic_rank_corr``: Spearman's rank correlation, per pair, between ``Q(s, a_k, g)`` and the
  candidates' progress, averaged (1: the critic orders every direction by how far it gets; 0: no
  relation);
* ``actor_cos_path`` and ``actor_cos_straight``: cosine between ``π(s, g)`` and the direction in which
  the shortest path leaves the start (:meth:`~envs.adapter.StateGoalAdapter.path_direction`), and
  the straight line to the goal — which of the two the policy follows.

Beyond the first moves, ``episode ends`` follows the policy through whole episodes on the run's own
fixed evaluation set (the 50 pairs and noise every evaluation used,
:func:`coe_mj.training.trainer.run_fixed_set`)
and says how the failing episodes fail: ``stalled`` — the ball moved less than ``STILL`` (a tenth of a
cell) over the last ``WINDOW`` steps, pinned against a wall or resting (a fixed point of the policy);
else still moving when time ran out (circling, oscillating, or too slow); with the true steps left at
the end and at the closest approach (sampled every ``EVERY`` steps). At each stall point the
first-move measures are taken again (``stalls``, :func:`stall_points`): whether a way out exists,
whether the critic points to it, and whether the actor follows its own critic there. And the critic
is run as a policy (:func:`greedy_actor`, its best-rated action at every step) through the same
evaluation episodes: what the critic knows, apart from how well the actor climbs it.

Pairs are split by whether they must go around a wall (:meth:`~envs.adapter.StateGoalAdapter.detour`),
where the path and the straight line part ways, and by true distance bucket. The straight push
(``adapter.straight_action``) is scored on the same pairs, the no-learning reference. It is a
first-steps measure from rest, not a whole-trajectory one.

    .venv/bin/coe-mj audit policy results/her_large_twin/runs/*+her-seed? \\
        --json results/her_large_twin/policy_audit.json --md results/her_large_twin/policy_audit.md
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.ddpg import SATURATED
from coe_base.errors import ConfigError
from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, provenance
from coe_mj.experiments.sweep import variant_of
from coe_mj.training.checkpoint import agent_from_checkpoint, read_config
from coe_mj.training.config import TrainConfig
from coe_mj.training.values import ValueProbe, bucket_of, learned_steps
from envs.adapter import make_adapter

METRICS = ("actor_progress", "critic_argmax_progress", "critic_rank_corr", "actor_cos_path",
           "actor_cos_straight")


def unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.where(n > 1e-12, x / np.maximum(n, 1e-12), 0.0)


def rank_corr(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman's correlation of each row of ``x`` with the same row of ``y`` (ties share their mean
    rank; a row of constant ranks gives 0)."""
    from scipy.stats import rankdata

    rx, ry = rankdata(x, axis=-1), rankdata(y, axis=-1)
    rx, ry = rx - rx.mean(-1, keepdims=True), ry - ry.mean(-1, keepdims=True)
    den = np.sqrt((rx * rx).sum(-1) * (ry * ry).sum(-1))
    return np.where(den > 0, (rx * ry).sum(-1) / np.maximum(den, 1e-12), 0.0)


def candidates(directions: int) -> np.ndarray:
    """``[K, 2]``: full-force actions at equal angles, on the boundary of the box ``[-1, 1]²``."""
    theta = 2 * np.pi * np.arange(directions) / directions
    d = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    return d / np.abs(d).max(axis=-1, keepdims=True)


class Progress:
    """How much shorter the free path to the goal gets when an action is held for ``hold`` steps from
    rest, in PointMaze's own physics (``point_env``: its action clip and velocity clip included)."""

    def __init__(self, adapter, hold: int = 10):
        env = adapter.make_env()
        env.reset(seed=0)
        self.point = getattr(env.unwrapped, "point_env", None)
        if self.point is None:
            raise ConfigError(f"{adapter.env_id}: the policy audit needs PointMaze's ball (point_env)")
        self.adapter, self.hold, self.env = adapter, hold, env

    def end_positions(self, positions: np.ndarray, actions: np.ndarray) -> np.ndarray:
        out = np.empty_like(positions, dtype=np.float64)
        for i, (p, a) in enumerate(zip(positions, actions, strict=True)):
            self.point.set_state(np.asarray(p, np.float64), np.zeros(2))
            for _ in range(self.hold):
                self.point.step(a)
            out[i] = self.point.data.qpos[:2]
        return out

    def __call__(self, positions: np.ndarray, goals: np.ndarray, actions: np.ndarray) -> np.ndarray:
        end = self.end_positions(positions, actions)
        return self.adapter.path_length(positions, goals) - self.adapter.path_length(end, goals)


def per_action(f: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], x: np.ndarray,
               goals: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """``[n, K]``: ``f(x, a, g)`` (a critic's ``q``) of each row of ``x`` with each of its K actions, in
    one batched call; ``actions`` is ``[K, d]`` (the same for every row) or ``[n, K, d]``."""
    n = len(x)
    acts = np.broadcast_to(actions, (n, *np.shape(actions)[-2:]))
    k = acts.shape[1]
    return np.asarray(f(np.repeat(x, k, axis=0), acts.reshape(n * k, -1),
                        np.repeat(goals, k, axis=0))).reshape(n, k)


def candidate_gains(progress: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                    positions: np.ndarray, goals: np.ndarray, directions: int) -> np.ndarray:
    """``[n, K]``: the progress of each candidate action (:func:`candidates`) from each position."""
    return per_action(lambda p, a, g: progress(p, g, a), positions, goals, candidates(directions))


def headings(act: Callable[[np.ndarray, np.ndarray], np.ndarray],
             q: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None,
             progress: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
             starts: np.ndarray, positions: np.ndarray, goals: np.ndarray, path_dir: np.ndarray,
             directions: int = 16, gains: np.ndarray | None = None,
             values: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per pair: the measures of the module docstring. ``starts`` are the start states, ``positions``
    their achieved goals; ``act(starts, goals)`` gives the actions, ``q(starts[n·K], actions[n·K],
    goals[n·K])`` the critic's values (None: no critic measures), ``progress(positions, goals,
    actions)`` what an action gains; ``gains`` and ``values`` the candidates' progress and critic
    values (``[n, K]`` each, computed when None)."""
    a = np.asarray(act(starts, goals))[..., : path_dir.shape[-1]]
    n = len(starts)
    if gains is None:
        gains = candidate_gains(progress, positions, goals, directions)
    best = np.maximum(gains.max(-1), 1e-9)
    out = {"actor_progress": progress(positions, goals, a) / best,
           "actor_cos_path": (unit(a) * path_dir).sum(-1),
           "actor_cos_straight": (unit(a) * unit(goals - positions)).sum(-1)}
    if q is not None:
        if values is None:
            values = per_action(q, starts, goals, candidates(directions))
        out["critic_argmax_progress"] = gains[np.arange(n), values.argmax(-1)] / best
        out["critic_rank_corr"] = rank_corr(values, gains)
    return out


def sight_groups(detour: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The pair groups every table splits by: all pairs, those in sight, those around a wall."""
    return [("all", np.ones_like(detour)), ("line of sight", ~detour), ("around a wall", detour)]


def group_rows(per_pair: dict[str, np.ndarray], detour: np.ndarray, steps: np.ndarray,
               edges: tuple[int, ...]) -> list[dict[str, Any]]:
    """Means of each measure over pair groups: :func:`sight_groups`, then each distance bucket."""
    groups = sight_groups(detour)
    b = bucket_of(steps, edges)
    groups += [(f"{edges[i]}-{edges[i + 1] - 1} steps", b == i) for i in range(len(edges) - 1)]
    rows = []
    for name, sel in groups:
        row: dict[str, Any] = {"group": name, "pairs": int(sel.sum())}
        for k, v in per_pair.items():
            row[k] = float(v[sel].mean()) if sel.any() else None
        rows.append(row)
    return rows


def critic_values(agent) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """``Q(s, a, g)`` of the agent's online critic, numpy in and out (the smaller estimate with twin
    critics, as the actor reads it)."""
    def q(s: np.ndarray, a: np.ndarray, g: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            st, at, gt = agent.tensors(s, a, g)
            return agent.q(st, at, gt).cpu().numpy()

    return q


def actor_head_input(agent) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
    """``max_j |x_j|`` of the actor's tanh input at ``(s, g)`` (:meth:`agents.networks.Actor.preactivation`),
    numpy in and out; None for an agent without such an actor."""
    actor = getattr(agent, "actor", None)
    if not hasattr(actor, "preactivation"):
        return None

    def size(s: np.ndarray, g: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            st, gt = agent.tensors(s, g)
            return actor.preactivation(st, gt).abs().amax(-1).cpu().numpy()

    return size


def critic_gradient(agent) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """``∇_a Q(s, a, g)`` of the same online critic as :func:`critic_values` (the slope the actor
    climbs), numpy in and out; the critic's parameters are left without gradients."""
    def grad(s: np.ndarray, a: np.ndarray, g: np.ndarray) -> np.ndarray:
        st, at, gt = agent.tensors(s, a, g)
        at.requires_grad_(True)
        with torch.enable_grad():
            (da,) = torch.autograd.grad(agent.q(st, at, gt).sum(), at)
        return da.cpu().numpy()

    return grad


class Reference:
    """What every run of one env shares: the probe pairs, the path's directions, which pairs go around
    a wall, the candidates' progress and the straight push's rows (computed once per env)."""

    def __init__(self, adapter, directions: int, hold: int, eval_episodes: int):
        self.adapter, self.directions, self.hold = adapter, directions, hold
        self.eval_episodes = eval_episodes
        self.batch = adapter.make_batch(eval_episodes)
        self.probe = ValueProbe.for_adapter(adapter)
        self.starts = adapter.goal_to_state(self.probe.starts)
        self.path_dir = adapter.path_direction(self.probe.starts, self.probe.goals)
        self.detour = adapter.detour(self.probe.starts, self.probe.goals)
        self.progress = Progress(adapter, hold)
        self.gains = candidate_gains(self.progress, self.probe.starts, self.probe.goals, directions)
        self.straight_push = self.rows(adapter.straight_action, None)
        self.straight_push_ends = self.ends(adapter.straight_action)

    def rows(self, act, q) -> list[dict[str, Any]]:
        per_pair = headings(act, q, self.progress, self.starts, self.probe.starts, self.probe.goals,
                            self.path_dir, self.directions, self.gains)
        return group_rows(per_pair, self.detour, self.probe.steps, self.probe.edges)

    def ends(self, act, value=None, gamma: float = 0.99) -> list[dict[str, Any]]:
        return end_rows(episode_ends(self.adapter, act, self.batch, value, gamma), self.adapter.cell_size)


def audit(run_dir: Path, ref: Reference) -> dict[str, Any]:
    agent, cfg = agent_from_checkpoint(run_dir, ref.adapter)
    q = critic_values(agent)
    ends = episode_ends(ref.adapter, agent.act, ref.batch, agent.value, cfg.gamma)
    return {"run": str(run_dir), "variant": variant_of(run_dir.name), "env": cfg.env,
            "seed": cfg.seed, "rows": ref.rows(agent.act, q),
            "episode_ends": end_rows(ends, ref.adapter.cell_size),
            "stalls": stall_rows(stall_points(ends, agent.act, q, ref.progress, ref.directions, cfg.gamma,
                                              critic_gradient(agent), actor_head_input(agent))),
            "greedy_episode_ends": ref.ends(greedy_actor(agent.act, q, ref.directions), agent.value,
                                            cfg.gamma),
            "curve": curve_facts(run_dir)}


_WORKER_REF: Reference | None = None  # a --jobs worker's own Reference


def _start_worker(env: str, env_kwargs: dict[str, Any], directions: int, hold: int,
                  eval_episodes: int) -> None:
    global _WORKER_REF
    torch.set_num_threads(1)
    _WORKER_REF = Reference(make_adapter(env, env_kwargs), directions, hold, eval_episodes)


def _audit_in_worker(run_dir: str) -> dict[str, Any]:
    assert _WORKER_REF is not None
    return audit(Path(run_dir), _WORKER_REF)


def audit_all(runs: list[Path], ref: Reference, env_kwargs: dict[str, Any],
              jobs: int) -> list[dict[str, Any]]:
    """:func:`audit` of every run, in ``jobs`` processes of one torch thread each (the same rows as
    one process: every measure is deterministic), in the order given."""
    if jobs <= 1 or len(runs) <= 1:
        return [audit(r, ref) for r in runs]
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    init = (ref.adapter.env_id, env_kwargs, ref.directions, ref.hold, ref.eval_episodes)
    with ProcessPoolExecutor(max_workers=min(jobs, len(runs)), mp_context=get_context("spawn"),
                             initializer=_start_worker, initargs=init) as pool:
        return list(pool.map(_audit_in_worker, [str(r) for r in runs]))


def curve_facts(run_dir: Path) -> dict[str, float] | None:
    """From a compare_her run's ``curve.json`` (None without one): the final evaluation success, the
    final success on the pairs around a wall, and the largest drop of evaluation success from its
    running best over the second half of the evaluations (how unstable the policy is late on)."""
    path = Path(run_dir) / "curve.json"
    if not path.is_file():
        return None
    c = json.loads(path.read_text())
    y = np.array([p[1] for p in c["curve"]], dtype=np.float64)
    late = y[len(y) // 2:]
    detour = c.get("detour_curve") or []
    return {"final_success": float(y[-1]),
            "final_detour_success": float(detour[-1][1]) if detour else None,
            "drawdown_second_half": float((np.maximum.accumulate(late) - late).max())}


def correlations(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Across runs: Spearman's ρ (and its p-value) of each measure with the run's final success — the
    measure on every pair against success on the evaluation set, on the pairs around a wall against
    success around the wall."""
    from scipy.stats import spearmanr

    out = []
    for group, key in (("all", "final_success"), ("around a wall", "final_detour_success")):
        runs = [r for r in results if r.get("curve") and r["curve"].get(key) is not None]
        for m in METRICS:
            pairs = [(next(x[m] for x in r["rows"] if x["group"] == group), r["curve"][key]) for r in runs]
            pairs = [(a, b) for a, b in pairs if a is not None]
            if len(pairs) < 3:
                continue
            rho, p = spearmanr(*zip(*pairs, strict=True))
            out.append({"group": group, "measure": m, "against": key, "runs": len(pairs),
                        "spearman": float(rho), "p_value": float(p)})
    return out


WINDOW, STILL, EVERY = 50, 0.1, 10
END_KEYS = ("failures", "stalled_fraction", "steps_left", "closest_steps", "action_size",
            "value_error_at_end")
FRACTIONS = ("stalled_fraction", "action_size")  # shown to two decimals, the other end keys to one


def episode_ends(adapter, act: Callable[[np.ndarray, np.ndarray], np.ndarray], batch,
                 value: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 gamma: float = 0.99) -> dict[str, np.ndarray]:
    """Per evaluation pair (the episodes of :func:`coe_mj.training.trainer.run_fixed_set`, the
    evaluation's own):
    success, whether it must go around a wall, and for the episode's end how far the ball
    moved over its last ``WINDOW`` steps, the true steps left, and the fewest true steps left at any
    ``EVERY``-th step (the closest approach). With ``value(states, goals)`` (the critic's ``V``), also
    what it believes at the end: ``log_γ V`` minus the true steps left (negative: the goal seems nearer
    than it can be from where the ball stopped). ``action_size``: the episode's mean over its steps of
    ``max_j |a_j|`` (1: full force on some axis at every step; near 0: the ball is barely pushed)."""
    from coe_mj.training.trainer import run_fixed_set

    n = batch.num_envs
    ring: list[np.ndarray] = []  # the positions of the last WINDOW steps, [n, goal_dim] each
    size_sum, size_steps = np.zeros(n), np.zeros(n)
    size_now = np.zeros(n)

    def acting(s: np.ndarray, g: np.ndarray) -> np.ndarray:
        a = np.asarray(act(s, g))
        size_now[:] = np.abs(a).max(-1)
        return a

    end, end_state = np.zeros((n, adapter.goal_dim)), np.zeros((n, adapter.state_dim))
    closest, moved = np.full(n, np.inf), np.zeros(n)

    def observe(t: int, obs: dict[str, np.ndarray], live: np.ndarray, ended: np.ndarray) -> None:
        size_sum[live] += size_now[live]
        size_steps[live] += 1
        pos = adapter.achieved(obs)
        ring.append(pos)
        del ring[:-WINDOW]
        if (t + 1) % EVERY == 0 and live.any():
            closest[live] = np.minimum(closest[live], adapter.true_steps(pos[live], adapter.goal(obs)[live]))
        end[ended], end_state[ended] = pos[ended], adapter.state(obs)[ended]
        if ended.any():
            moved[ended] = np.linalg.norm(np.stack(ring)[:, ended] - pos[ended], axis=-1).max(axis=0)

    success, starts, goals = run_fixed_set(adapter, batch, acting, observe)
    start = adapter.state_to_goal(starts)
    closest = np.minimum(closest, adapter.true_steps(start, goals).astype(np.float64))
    left = adapter.true_steps(end, goals).astype(np.float64)
    closest = np.minimum(closest, left)
    out = {"success": success, "detour": adapter.detour(start, goals), "moved": moved,
           "steps_left": left, "closest_steps": closest, "end": end, "end_state": end_state, "goals": goals,
           "action_size": size_sum / np.maximum(size_steps, 1)}
    if value is not None:
        out["value_error_at_end"] = learned_steps(value(end_state, goals), gamma) - left
    return out


def end_rows(ends: dict[str, np.ndarray], cell: float) -> list[dict[str, Any]]:
    """Over the failing episodes of each pair group: how many, the fraction ``stalled`` (moved less
    than ``STILL`` cells over the last ``WINDOW`` steps), the mean true steps left at the end and at
    the closest approach, and the mean ``action_size`` (:func:`episode_ends`)."""
    rows = []
    fail = ~ends["success"]
    for name, sel in sight_groups(ends["detour"]):
        f = fail & sel
        rows.append({"group": name, "pairs": int(sel.sum()), "failures": int(f.sum()),
                     "stalled_fraction": float((ends["moved"][f] < STILL * cell).mean()) if f.any() else None,
                     "steps_left": float(ends["steps_left"][f].mean()) if f.any() else None,
                     "closest_steps": float(ends["closest_steps"][f].mean()) if f.any() else None,
                     "action_size": float(ends["action_size"][f].mean()) if f.any() else None})
        if "value_error_at_end" in ends:
            rows[-1]["value_error_at_end"] = float(ends["value_error_at_end"][f].mean()) if f.any() else None
    return rows


STALL_KEYS = ("stalls", "best_gain_cells", "actor_progress", "critic_argmax_progress", "critic_knows_way",
              "chance_knows_way", "critic_rank_corr", "q_spread_steps", "actor_gap_steps", "action_size",
              "grad_cos_path", "grad_cos_actor", "head_input", "saturated")
KNOWS_WAY = 0.5


def stall_points(ends: dict[str, np.ndarray], act: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 q: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], progress: Progress,
                 directions: int, gamma: float,
                 q_grad: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
                 head_input: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
                 ) -> dict[str, np.ndarray]:
    """Why a stalled episode stays stalled: the first-move measures of :func:`headings`, taken where
    each stalled failure ended (:func:`episode_ends`; the ball is at rest there, so the audit's moves
    from rest apply) instead of at a probe start. Per stall point, beside them:

    * ``best_gain_cells``: the best candidate's progress in cells (a way out exists when it is > 0);
    * ``critic_knows_way``: 1 where the critic's best candidate makes at least ``KNOWS_WAY`` of the
      best progress — the critic points out of the stall and the actor does not follow;
    * ``chance_knows_way``: the fraction of the candidates that make that much, what a critic that
      picks a direction at random scores;
    * ``q_spread_steps``: the spread of ``log_γ Q(s, a_k, g)`` over the candidates, in steps (near 0:
      a flat critic, which gives the actor no gradient to follow);
    * ``actor_gap_steps``: ``log_γ Q(s, π(s, g), g)`` minus the best candidate's ``log_γ Q`` (> 0: the
      critic itself rates a full push in another direction above the actor's action, so the actor has
      not found the maximum of its own critic);
    * ``action_size``: ``max |π(s, g)|`` per axis (1: pushing at full force, pinned against a wall;
      near 0: resting at a fixed point of the policy);
    * with ``q_grad`` (``∇_a Q``, :func:`critic_gradient`), the critic's slope at the actor's action:
      ``grad_cos_path``, its cosine with the way out (the direction the shortest path leaves in; > 0:
      following the slope turns the actor out of the stall), and ``grad_cos_actor``, its cosine with
      the actor's own push (near 1: the critic asks for more of the same push, which the action
      bound, or the wall, does not allow — the pin is a maximum of the critic on the action box);
    * with ``head_input`` (:func:`actor_head_input`), ``head_input``: the largest ``|x|`` of the actor's
      tanh input ``x``, and ``saturated``: 1 where it exceeds :data:`agents.ddpg.SATURATED` (3), where
      the head's slope is under 0.01 and the critic's slope barely reaches the actor's weights."""
    sel = ~ends["success"] & (ends["moved"] < STILL * progress.adapter.cell_size)
    s, p, g = ends["end_state"][sel], ends["end"][sel], ends["goals"][sel]
    out: dict[str, np.ndarray] = {"detour": ends["detour"][sel]}
    if not sel.any():
        return out
    gains = candidate_gains(progress, p, g, directions)
    values = per_action(q, s, g, candidates(directions))
    way = progress.adapter.path_direction(p, g)
    out |= headings(act, q, progress, s, p, g, way, directions, gains, values)
    steps = learned_steps(values, gamma)
    a = np.asarray(act(s, g))[..., : g.shape[-1]]
    out["best_gain_cells"] = gains.max(-1) / progress.adapter.cell_size
    out["critic_knows_way"] = (out["critic_argmax_progress"] >= KNOWS_WAY).astype(np.float64)
    out["chance_knows_way"] = (gains >= KNOWS_WAY * gains.max(-1, keepdims=True)).mean(-1)
    out["q_spread_steps"] = steps.max(-1) - steps.min(-1)
    out["actor_gap_steps"] = learned_steps(q(s, a, g), gamma) - steps.min(-1)
    out["action_size"] = np.abs(a).max(-1)
    if q_grad is not None:
        slope = unit(np.asarray(q_grad(s, a, g))[..., : g.shape[-1]])
        out["grad_cos_path"] = (slope * way).sum(-1)
        out["grad_cos_actor"] = (slope * unit(a)).sum(-1)
    if head_input is not None:
        out["head_input"] = np.asarray(head_input(s, g))
        out["saturated"] = (out["head_input"] > SATURATED).astype(np.float64)
    return out


def greedy_actor(act: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 q: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                 directions: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The critic's own choice as a policy: at each state, of the actor's action ``π(s, g)`` and the
    ``directions`` full-force candidates, the one with the highest ``Q(s, a, g)``. Run through the
    evaluation episodes beside the actor, it separates what the critic knows from how well the actor
    climbs it: where it succeeds and the actor stalls, the critic knew the way and the actor did not
    find it."""
    cand = candidates(directions)

    def greedy(s: np.ndarray, g: np.ndarray) -> np.ndarray:
        a = np.asarray(act(s, g))
        if a.shape[-1] != cand.shape[-1]:
            raise ConfigError(f"the greedy policy needs 2-d actions, the actor gives {a.shape[-1]}")
        n = len(s)
        options = np.concatenate([a[:, None, :], np.broadcast_to(cand, (n, *cand.shape))], axis=1)
        return options[np.arange(n), per_action(q, s, g, options).argmax(-1)]

    return greedy


def stall_rows(points: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Means of :func:`stall_points`' measures over the stalls of each :func:`sight_groups` group."""
    rows = []
    for name, sel in sight_groups(points["detour"]):
        row: dict[str, Any] = {"group": name, "stalls": int(sel.sum())}
        for key in STALL_KEYS[1:]:
            row[key] = float(points[key][sel].mean()) if sel.any() and key in points else None
        rows.append(row)
    return rows


def seed_mean(tables: list[list[dict[str, Any]]], i: int, key: str, fmt: str = "{:.2f}") -> str:
    """A table cell: the mean over runs of row ``i``'s ``key`` (runs without it left out), formatted;
    "—" where no run has it."""
    vals = [rows[i][key] for rows in tables if rows[i].get(key) is not None]
    return fmt.format(np.mean(vals)) if vals else "—"


def table(results: list[dict[str, Any]], straight_push: list[dict[str, Any]],
          straight_push_ends: list[dict[str, Any]] | None = None,
          corr: list[dict[str, Any]] | None = None) -> str:
    """Markdown: per variant, the seed means of each measure on each pair group, and the straight push;
    how the failing evaluation episodes end; the runs' curves and the correlations across runs
    (``corr``, :func:`correlations` of ``results`` when None)."""
    variants = list(dict.fromkeys(r["variant"] for r in results))
    lines = []
    for i, group in enumerate(straight_push):
        lines += [f"**{group['group']}** ({group['pairs']} pairs)", "",
                  "| variant | runs | " + " | ".join(METRICS) + " |",
                  "| --- | ---: |" + " ---: |" * len(METRICS)]
        sources = [(v, [r["rows"] for r in results if r["variant"] == v]) for v in variants]
        for name, src in sources + [("straight push", [straight_push])]:
            cells = [seed_mean(src, i, m) for m in METRICS]
            runs = "—" if name == "straight push" else str(len(src))
            lines.append(f"| {name} | {runs} | " + " | ".join(cells) + " |")
        lines.append("")
    if straight_push_ends is not None:
        n = straight_push_ends[0]["pairs"]
        lines += [f"**How the failing evaluation episodes end** (the runs' own {n} evaluation pairs; "
                  f"stalled: moved under {STILL} cells in the last {WINDOW} steps; seed means)",
                  "", "| variant | pairs | failures | stalled | true steps left | closest approach, steps "
                  "| action size | value error at the end, steps |",
                  "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        sources = [(v, [r["episode_ends"] for r in results if r["variant"] == v]) for v in variants]
        for name, src in sources + [("straight push", [straight_push_ends])]:
            for i, group in enumerate(straight_push_ends):
                cells = [seed_mean(src, i, k, "{:.2f}" if k in FRACTIONS else "{:.1f}")
                         for k in END_KEYS]
                lines.append(f"| {name} | {group['group']} ({group['pairs']}) | " + " | ".join(cells) + " |")
        lines.append("")
    if any(r.get("stalls") for r in results):
        lines += ["**Where the failing episodes stall: does the critic know the way out?** (the first-move "
                  f"measures at each stall point, `stall_points`; knows the way: its best direction makes "
                  f"at least {KNOWS_WAY} of the best progress; seed means)", "",
                  "| variant | pairs | " + " | ".join(STALL_KEYS) + " |",
                  "| --- | --- |" + " ---: |" * len(STALL_KEYS)]
        for v in variants:
            src = [r["stalls"] for r in results if r["variant"] == v and r.get("stalls")]
            for i, group in enumerate(src[0] if src else []):
                cells = [seed_mean(src, i, k) for k in STALL_KEYS]
                lines.append(f"| {v} | {group['group']} | " + " | ".join(cells) + " |")
        lines.append("")
    if any(r.get("greedy_episode_ends") for r in results):
        lines += ["**The critic as a policy** (`greedy_actor`: at each step, of the actor's action and "
                  "the candidates, the one the critic rates highest; success on the evaluation pairs, "
                  "seed means)",
                  "", "| variant | pairs | actor's success | critic's greedy success | greedy's stalled "
                  "fraction of failures |", "| --- | --- | ---: | ---: | ---: |"]
        for v in variants:
            mine_runs = [r for r in results if r["variant"] == v and r.get("greedy_episode_ends")]
            own = [r["episode_ends"] for r in mine_runs]
            greedy = [r["greedy_episode_ends"] for r in mine_runs]
            for i, group in enumerate(greedy[0] if greedy else []):
                if not group["pairs"]:
                    continue
                mine = np.mean([1 - rows[i]["failures"] / rows[i]["pairs"] for rows in own])
                theirs = np.mean([1 - rows[i]["failures"] / rows[i]["pairs"] for rows in greedy])
                name = f"{group['group']} ({group['pairs']})"
                lines.append(f"| {v} | {name} | {mine:.2f} | {theirs:.2f} | "
                             f"{seed_mean(greedy, i, 'stalled_fraction')} |")
        lines.append("")
    facts = [(v, [r["curve"] for r in results if r["variant"] == v and r.get("curve")]) for v in variants]
    if any(f for _, f in facts):
        lines += ["**The runs' own curves** (seed means; `curve.json`)", "",
                  "| variant | runs | final success | final success around a wall | largest drop, 2nd half |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        for v, f in facts:
            if f:
                cells = [np.mean([x[k] for x in f if x[k] is not None] or [np.nan])
                         for k in ("final_success", "final_detour_success", "drawdown_second_half")]
                lines.append(f"| {v} | {len(f)} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
        lines.append("")
    corr = correlations(results) if corr is None else corr
    if corr:
        lines += ["**Across runs: each measure against the run's final success** (Spearman's ρ, p-value)", "",
                  "| pairs | against | runs | " + " | ".join(METRICS) + " |",
                  "| --- | --- | ---: |" + " ---: |" * len(METRICS)]
        for group in dict.fromkeys(c["group"] for c in corr):
            got = {c["measure"]: c for c in corr if c["group"] == group}
            first = next(iter(got.values()))
            cells = [f"{got[m]['spearman']:+.2f} ({got[m]['p_value']:.2f})" if m in got else "—"
                     for m in METRICS]
            lines.append(f"| {group} | {first['against']} | {first['runs']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj audit policy``."""
    ap.add_argument("runs", nargs="+", type=Path, help="finished run folders (one env)")
    ap.add_argument("--directions", type=int, default=16,
                    help="full-length actions at equal angles that the critic ranks (default 16)")
    ap.add_argument("--hold", type=int, default=10,
                    help="env steps an action is held from rest to measure its progress (default 10)")
    ap.add_argument("--json", type=Path, default=None, help="write the rows and provenance here")
    ap.add_argument("--md", type=Path, default=None, help="write the seed-mean tables here")
    ap.add_argument("--jobs", type=int, default=1,
                    help="runs audited side by side, one process of one torch thread each (default 1; at "
                         "most one per core)")


def run(args: argparse.Namespace) -> int:
    """``coe-mj audit policy``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    if args.directions < 2:
        raise ConfigError(f"--directions must be >= 2, got {args.directions}")
    if args.hold < 1:
        raise ConfigError(f"--hold must be >= 1, got {args.hold}")
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    torch.set_num_threads(1)
    cfgs = [TrainConfig.from_dict(read_config(r)) for r in args.runs]
    envs = sorted({c.env for c in cfgs})
    if len(envs) > 1:
        raise ConfigError(f"the runs are of several envs {envs}; pass one env's runs")
    sizes = sorted({c.eval_episodes for c in cfgs})
    if len(sizes) > 1:
        raise ConfigError(f"the runs have evaluation sets of several sizes {sizes}; pass runs of one")
    ref = Reference(make_adapter(cfgs[0].env, cfgs[0].env_kwargs), args.directions, args.hold, sizes[0])
    results = audit_all(args.runs, ref, cfgs[0].env_kwargs, args.jobs)
    corr = correlations(results)
    md = table(results, ref.straight_push, ref.straight_push_ends, corr)
    print(md)
    if args.json:
        atomic_write_json(args.json, {"env": envs[0], "directions": args.directions, "hold": args.hold,
                                      "results": results, "straight_push": ref.straight_push,
                                      "straight_push_episode_ends": ref.straight_push_ends,
                                      "correlations": corr, **provenance()})
        print(f"wrote {args.json}")
    if args.md:
        atomic_write_bytes(args.md, (md + "\n").encode())
        print(f"wrote {args.md}")
    return 0


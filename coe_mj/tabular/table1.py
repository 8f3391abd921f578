"""The Table 1 measurement (paper §6.1): sweeps until values, and the greedy policy, are optimal.

For start–goal pairs grouped by their BFS distance ``d``, two counts per algorithm:

* value steps — the first sweep ``k`` after which ``V(s, g) = γ^d(s, g)`` exactly (the tables only
  ever improve, so it stays exact);
* policy steps — the first sweep ``k`` from which, at every later sweep too, the greedy policy
  ``a = argmax_a Q(x, a, g) = argmax_a γ·V(T(x, a), g)`` (ties to the first of up/down/left/right)
  walks from ``s`` to ``g`` in exactly ``d`` moves, i.e. along a shortest path. Every move costs a
  step, a move that stays put too; in the product form ``V(x, x)·V(x, g)`` staying would tie with
  progress, because ``V(x, x) = 1``.

Sweep 0 is the table right after initialisation. The theoretical rows are ``d`` for VI from the
zero start and ``⌈log2 d⌉`` for COE-VI (§4.2.1).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from coe_base.device import resolve_device
from coe_base.errors import ConfigError
from coe_mj.artifacts import available_memory
from coe_mj.tabular.boards import Board, bfs_distances
from coe_mj.tabular.minplus import distance_dtype
from coe_mj.tabular.vi import (
    AllStatesSubgoal,
    NextStateSubgoal,
    value_iteration,
)

PAPER_DISTANCES = (2, 10, 25, 50)
LONGER_DISTANCES = (100, 250, 500, 1000, 2500, 5000, 10000)
THEORY_DISTANCES = (100, 1000, 10000)


def default_distances(max_distance: int) -> list[int]:
    """The paper's 2, 10, 25, 50, then the longer round distances the board has."""
    return [d for d in PAPER_DISTANCES + LONGER_DISTANCES if d <= max_distance]


def parse_distances(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--distances must be comma-separated integers, got {text!r}") from None
    if not out or any(d < 1 for d in out):
        raise ConfigError(f"--distances must be positive integers, got {text!r}")
    return sorted(set(out))


def sample_pairs(dist: np.ndarray, distance: int, limit: int, rng: np.random.Generator) -> np.ndarray:
    """Up to ``limit`` (s, g) pairs at exactly ``distance``, drawn without replacement."""
    pairs = np.argwhere(dist == distance)
    if len(pairs) > limit:
        pairs = pairs[np.sort(rng.choice(len(pairs), size=limit, replace=False))]
    return pairs


def greedy_reaches(d: np.ndarray, board: Board, starts: np.ndarray, goals: np.ndarray,
                   steps: np.ndarray) -> np.ndarray:
    """Roll the greedy policy of table ``d`` out from every start for its ``steps`` moves, all pairs at
    once; True where it then stands on the goal (a shortest path, since ``steps`` is the distance)."""
    x = starts.copy()
    rows = np.arange(len(x))
    for t in range(int(steps.max(initial=0))):
        nbr = board.transitions[x]                              # (P, 4)
        a = d[nbr, goals[:, None]].argmin(axis=1)              # max_a γ·V(T(x,a), g)
        x = np.where(t < steps, nbr[rows, a], x)
    return x == goals


@dataclass
class PairTracker:
    """Follows the sampled pairs through the sweeps of one algorithm (an ``on_sweep`` callback)."""

    board: Board
    pairs: np.ndarray
    target: np.ndarray
    column_goal: int | None = None
    value_step: np.ndarray = field(init=False)
    last_policy_fail: np.ndarray = field(init=False)
    columns: list[np.ndarray] = field(default_factory=list)
    seconds: float = 0.0

    def __post_init__(self) -> None:
        self.value_step = np.full(len(self.pairs), -1, dtype=np.int64)
        self.last_policy_fail = np.full(len(self.pairs), -1, dtype=np.int64)

    def __call__(self, k: int, d: torch.Tensor, inf: int) -> None:
        t0 = time.perf_counter()
        dn = d.cpu().numpy()
        s, g = self.pairs[:, 0], self.pairs[:, 1]
        exact = dn[s, g] == self.target
        self.value_step[(self.value_step < 0) & exact] = k
        ok = greedy_reaches(dn, self.board, s, g, self.target)
        self.last_policy_fail[~ok] = k
        if self.column_goal is not None:
            col = dn[:, self.column_goal].astype(np.int64)
            self.columns.append(np.where(col >= inf, -1, col))
        self.seconds += time.perf_counter() - t0

    @property
    def policy_step(self) -> np.ndarray:
        return self.last_policy_fail + 1


#: Min-plus operations per second of one COE-VI sweep on this project's 2-core CPU machine
#: (results/bench_tabular.json: 1,747 states, 8 sweeps in 2.5 s); for the time estimate only.
MINPLUS_OPS_PER_SECOND = 1.7e10


def table_memory(n_states: int) -> int:
    """Peak bytes of :func:`run_table1` on ``n_states`` floor cells: the all-pairs tables are N² entries —
    BFS's float64 matrix and its int64 copy, then per algorithm the distance table, its successor and a
    temporary of the min-plus product, in :func:`~coe_mj.tabular.minplus.distance_dtype`."""
    item = torch.empty(0, dtype=distance_dtype(n_states)[0]).element_size()
    return int(n_states) ** 2 * (8 + 8 + 3 * item)


def check_table_budget(n_states: int, what: str, memory: int | None = None) -> None:
    """Refuse, before allocating anything, a board whose all-pairs tables do not fit in memory; the error
    says what is needed, what the machine has, and the work (N³ per COE sweep, about log2 N sweeps)."""
    need, have = table_memory(n_states), available_memory() if memory is None else memory
    if need <= 0.8 * have:
        return
    fits = int(math.isqrt(int(0.8 * have / (8 + 8 + 3 * 4))))
    sweeps = max(1, math.ceil(math.log2(max(2, n_states)))) + 1
    hours = float(n_states) ** 3 * sweeps / MINPLUS_OPS_PER_SECOND / 3600
    raise ConfigError(f"{what} has about {n_states:,} floor cells: its all-pairs tables need about "
                      f"{need / 2**30:.3g} GiB and this machine has {have / 2**30:.3g} GiB available "
                      f"(and the COE sweeps are about {float(n_states) ** 3 * sweeps:.1e} min-plus "
                      f"operations, "
                      f"~{hours:.2g} h here); boards up to about {fits:,} floor cells fit")


def estimated_floor_cells(size: int, layout: str, wall_prob: float) -> int:
    """Floor cells of a ``size``×``size`` board before it is drawn (random: expected; serpentine: exact
    count of its rows and gaps)."""
    if layout == "serpentine":
        return (size // 2 + size % 2) * size + size // 2
    return int(size * size * (1.0 - min(max(wall_prob, 0.0), 1.0)))


def run_table1(
    board: Board,
    distances: list[int] | None = None,
    pairs_per_distance: int = 200,
    seed: int = 0,
    device: str | None = "auto",
    vi_init: str = "zero",
    frame_goal: int | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Measure Table 1 on ``board``. Returns a JSON-ready dict (see ``coe-mj tabular --json``) and, under
    the key ``"_columns"``, the per-sweep ``D(·, frame_goal)`` of each algorithm for pictures."""
    if pairs_per_distance < 1:
        raise ConfigError(f"pairs per distance must be >= 1, got {pairs_per_distance}")
    check_table_budget(board.n_states, f"the board {board.name!r}")
    dev = resolve_device(device)
    t0 = time.perf_counter()
    dist = bfs_distances(board)
    bfs_seconds = time.perf_counter() - t0
    max_d = int(dist.max())
    wanted = distances if distances is not None else default_distances(max_d)
    rng = np.random.default_rng(seed)
    groups = [(d, sample_pairs(dist, d, pairs_per_distance, rng)) for d in wanted]
    pairs = np.concatenate([p for _, p in groups]) if groups else np.zeros((0, 2), dtype=np.int64)
    target = dist[pairs[:, 0], pairs[:, 1]] if len(pairs) else np.zeros(0, dtype=np.int64)

    results = {}
    for name, rule, init in (
        ("coe", AllStatesSubgoal(), "grounded"),
        ("vi", NextStateSubgoal(board, dev), vi_init),
    ):
        tracker = PairTracker(board, pairs, target, column_goal=frame_goal)
        bar = _bar(progress, name)
        cb = tracker if bar is None else _with_bar(tracker, bar)
        res = value_iteration(board, rule, init=init, device=dev, on_sweep=cb)
        if bar is not None:
            bar.close()
        final = res.distances.cpu().numpy().astype(np.int64)
        final[final >= res.inf] = -1
        results[name] = (res, tracker, bool(np.array_equal(final, dist)))

    rows = []
    offset = 0
    for d, p in groups:
        sl = slice(offset, offset + len(p))
        offset += len(p)
        row: dict[str, Any] = {"distance": d, "pairs": len(p)}
        for name in ("vi", "coe"):
            tr = results[name][1]
            row[f"{name}_value_steps"] = _mean(tr.value_step[sl])
            row[f"{name}_policy_steps"] = _mean(tr.policy_step[sl])
        rows.append(row)
    theory = [
        {"distance": d, "vi_value_steps": d, "coe_value_steps": math.ceil(math.log2(d)),
         "vi_policy_steps": d, "coe_policy_steps": math.ceil(math.log2(d))}
        for d in THEORY_DISTANCES
    ]
    out: dict[str, Any] = {
        "board": {"name": board.name, "shape": list(board.shape), "states": board.n_states,
                  "max_distance": max_d, "reachable_pairs": int((dist >= 0).sum())},
        "vi_init": vi_init,
        "device": str(dev),
        "rows": rows,
        "theory": theory,
        "sweeps": {name: results[name][0].sweeps for name in ("vi", "coe")},
        "exact": {name: results[name][2] for name in ("vi", "coe")},
        "seconds": {"coe": results["coe"][0].seconds, "vi": results["vi"][0].seconds,
                    "bfs": bfs_seconds,
                    "metrics": results["coe"][1].seconds + results["vi"][1].seconds},
    }
    if frame_goal is not None:
        out["_columns"] = {name: results[name][1].columns for name in ("vi", "coe")}
    return out


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


def _bar(progress: bool, name: str):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(desc=f"{name.upper():>3} sweeps", unit="sweep", leave=False)


def _with_bar(tracker: PairTracker, bar):
    def cb(k: int, d: torch.Tensor, inf: int) -> None:
        tracker(k, d, inf)
        if k:
            bar.update(1)

    return cb


def format_table(result: dict[str, Any]) -> str:
    """The result laid out like the paper's Table 1."""

    def f(x: float | None) -> str:
        if x is None:
            return "—"
        return f"{x:g}" if float(x).is_integer() else f"{x:.2f}"

    head = (f"{'Dist. to the goal':>18} {'pairs':>6} | {'#steps to Opt. Value':^19} | "
            f"{'#steps to Opt. Policy':^19}\n"
            f"{'':>18} {'':>6} | {'VI':>9} {'COE-VI':>9} | {'VI':>9} {'COE-VI':>9}")
    lines = [head, "Empirical results"]
    for r in result["rows"]:
        lines.append(f"{r['distance']:>18} {r['pairs']:>6} | {f(r['vi_value_steps']):>9} "
                     f"{f(r['coe_value_steps']):>9} | {f(r['vi_policy_steps']):>9} "
                     f"{f(r['coe_policy_steps']):>9}")
    lines.append("Theoretical guarantees")
    for r in result["theory"]:
        lines.append(f"{r['distance']:>18} {'':>6} | {r['vi_value_steps']:>9} {r['coe_value_steps']:>9} | "
                     f"{r['vi_policy_steps']:>9} {r['coe_policy_steps']:>9}")
    b, s = result["board"], result["seconds"]
    lines.append(
        f"board: {b['name']} ({b['states']} states, longest distance {b['max_distance']}); "
        f"sweeps to convergence VI {result['sweeps']['vi']}, COE-VI {result['sweeps']['coe']}; "
        f"exact vs BFS: VI {result['exact']['vi']}, COE-VI {result['exact']['coe']}"
    )
    lines.append(f"seconds: COE-VI {s['coe']:.2f}, VI {s['vi']:.2f}, BFS {s['bfs']:.2f} "
                 f"(metrics {s['metrics']:.2f}) on {result['device']}")
    return "\n".join(lines)

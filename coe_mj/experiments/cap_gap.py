"""How far a critic's learned distances sit from the speed cap (``target_cap=speed``), per distance
bucket of the value probe: ``log_γ V − (1 + max(0, L − slack))`` with ``L`` the adapter's map-free
``reach_steps``, beside the true distance's own gap to the cap. ~0 means the critic has become the cap.

    .venv/bin/coe-mj audit cap-gap \\
        results/her_umaze_anchored/runs/{ddpg+her,coe-ddpg-anchored+her}-seed{0,1,2,3,4}
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from coe_mj.training.checkpoint import agent_from_checkpoint
from coe_mj.training.values import ValueProbe, bucket_of, learned_steps


def mean_or_none(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


def fmt(xs: list[float | None]) -> str:
    return "[" + ", ".join("—" if x is None else f"{x:+.1f}" for x in xs) + "]"


def cap_gaps(run: Path) -> tuple[list[float | None], list[float | None], tuple[int, ...]]:
    """Per probe bucket (None where it is empty): learned − cap and true − cap, in steps."""
    agent, cfg = agent_from_checkpoint(run)
    a = agent.adapter
    probe = ValueProbe.for_adapter(a)
    learned = learned_steps(probe.values(agent, a), agent.gamma)
    cap = 1 + np.maximum(a.reach_steps(probe.starts, probe.goals) - cfg.target_cap_slack, 0)
    b = bucket_of(probe.steps, probe.edges)
    n = len(probe.edges) - 1
    return ([mean_or_none((learned - cap)[b == i]) for i in range(n)],
            [mean_or_none((probe.steps - cap)[b == i]) for i in range(n)], probe.edges)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj audit cap-gap``."""
    ap.add_argument("runs", nargs="+", type=Path)


def run(args: argparse.Namespace) -> int:
    """``coe-mj audit cap-gap``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    for path in args.runs:
        learned, true, edges = cap_gaps(path)
        spans = [f"{lo}-{hi - 1}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
        print(f"{path}: buckets {spans}")
        print(f"  learned − cap {fmt(learned)}; true − cap {fmt(true)}")
    return 0


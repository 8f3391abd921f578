#!/usr/bin/env python
"""How far a critic's learned distances sit from the speed cap (``target_cap=speed``), per distance
bucket of the value probe: ``log_γ V − (1 + max(0, L − slack))`` with ``L`` the adapter's map-free
``reach_steps``, beside the true distance's own gap to the cap. ~0 means the critic has become the cap.

    .venv/bin/python scripts/cap_gap.py \
        results/her_umaze_anchored/runs/{ddpg+her,coe-ddpg-anchored+her}-seed{0,1,2,3,4}
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coe_mj.checkpoint import agent_from_checkpoint  # noqa: E402
from coe_mj.errors import ConfigError  # noqa: E402
from coe_mj.values import ValueProbe, bucket_of, learned_steps  # noqa: E402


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    args = ap.parse_args(argv)
    try:
        for run in args.runs:
            learned, true, edges = cap_gaps(run)
            spans = [f"{lo}-{hi - 1}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)]
            print(f"{run}: buckets {spans}")
            print(f"  learned − cap {fmt(learned)}; true − cap {fmt(true)}")
    except ConfigError as e:
        print(f"cap_gap: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python
"""The small-product levers of ``agents/`` at the ``fast`` preset's sizes (hidden 128, batch 256: the
demo's and every PointMaze run's), each against the code without it, in one process, interleaved.

    .venv/bin/python scripts/bench_levers.py                     # writes results/bench_levers.json
    .venv/bin/python scripts/bench_levers.py --updates 50 --reps 2 --json /tmp/l.json

For DDPG and paper-form COE-DDPG on the numpy grid, updates per second of:

* ``levers``: the code as it is;
* ``torch_adam_step``: every optimiser step through ``torch.optim.Adam.step`` (the wrapper) instead of
  :meth:`agents.base.Adam.direct_step` (the same arithmetic, bit for bit);
* ``relu_copy``: the ReLUs out of place (``inplace=False``; the same values and gradients).

Each setting has its own trainer (same seed, so the same batches, and the critics' weights are checked
equal at the end); the settings take turns
for ``--reps`` rounds of ``--updates`` updates, so a change of machine load falls on all of them.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_agents import filled_trainer, timed, updates  # noqa: E402  (scripts/, this script's folder)

import agents.base as agent_base  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.trainer import Trainer  # noqa: E402

SETTINGS = ("levers", "torch_adam_step", "relu_copy")


def trainer(algo: str, setting: str) -> Trainer:
    tr = filled_trainer("fast", algo)
    if setting == "relu_copy":
        for net in tr.agent.modules().values():
            if isinstance(net, torch.nn.Module):
                for m in net.modules():
                    if isinstance(m, torch.nn.ReLU):
                        m.inplace = False
    with applied(setting):  # warm-up (torch's own step imports torch._dynamo on its first call)
        updates(tr, 10)
    return tr


@contextlib.contextmanager
def applied(setting: str):
    """``torch_adam_step``: agents.base's steps call ``opt.step()``."""
    real = agent_base._apply
    if setting == "torch_adam_step":
        agent_base._apply = lambda opt: opt.step()
    try:
        yield
    finally:
        agent_base._apply = real


def runner(setting: str, tr: Trainer) -> Callable[[int], None]:
    """``n`` updates of ``tr`` under ``setting`` (what :func:`bench_agents.timed` takes turns with)."""
    def run(n: int) -> None:
        with applied(setting):
            updates(tr, n)
    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=200, help="updates per round (default 200)")
    ap.add_argument("--reps", type=int, default=5, help="rounds per setting (default 5)")
    ap.add_argument("--json", type=Path, default=Path("results/bench_levers.json"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows: dict[str, dict[str, float]] = {}
    for algo in ("ddpg", "coe-ddpg"):
        trainers = {s: trainer(algo, s) for s in SETTINGS}
        rows[algo] = timed({s: runner(s, tr) for s, tr in trainers.items()}, args.updates * args.reps,
                           args.reps)
        ref = list(trainers["levers"].agent.critic.parameters())
        same = all(torch.equal(p, q) for s in SETTINGS[1:]
                   for p, q in zip(ref, trainers[s].agent.critic.parameters(), strict=True))
        rows[algo]["critic_weights_equal"] = same
        print(f"{algo}: " + ", ".join(f"{s} {rows[algo][s]:.1f} updates/s" for s in SETTINGS)
              + f"; weights equal after all rounds: {same}", flush=True)
    speedups = {algo: {s: r["levers"] / r[s] for s in SETTINGS[1:]} for algo, r in rows.items()}
    for algo, d in speedups.items():
        print(f"{algo}: " + ", ".join(f"{k} -> levers {v:.3f}x" for k, v in d.items()))
    atomic_write_json(args.json, {"preset": "fast", "updates": args.updates, "reps": args.reps,
                                  "updates_per_second": rows, "speedup_of_levers": speedups,
                                  "torch_threads": torch.get_num_threads(), **provenance()})
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

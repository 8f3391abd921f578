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
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import agents.base as agent_base  # noqa: E402
from coe_mj.artifacts import atomic_write_json, provenance  # noqa: E402
from coe_mj.training.config import preset_config  # noqa: E402
from coe_mj.training.trainer import Trainer  # noqa: E402

SETTINGS = ("levers", "torch_adam_step", "relu_copy")


def trainer(algo: str, setting: str) -> Trainer:
    from tqdm import tqdm

    cfg = preset_config("fast", algo=algo)
    tr = Trainer(cfg, Path(tempfile.mkdtemp()))
    tr._bar = tqdm(disable=True)
    tr.collect(cfg.exploration_steps, epoch=0, learn=False)
    tr.agent.prepare(tr.sample)
    if setting == "relu_copy":
        for net in tr.agent.modules().values():
            if isinstance(net, torch.nn.Module):
                for m in net.modules():
                    if isinstance(m, torch.nn.ReLU):
                        m.inplace = False
    with applied(setting):  # warm-up (torch's own step imports torch._dynamo on its first call)
        for _ in range(10):
            tr.agent.update(tr.sample())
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
        seconds = dict.fromkeys(SETTINGS, 0.0)
        for _ in range(args.reps):
            for s, tr in trainers.items():
                with applied(s):
                    t0 = time.perf_counter()
                    for _ in range(args.updates):
                        tr.agent.update(tr.sample())
                    seconds[s] += time.perf_counter() - t0
        n = args.updates * args.reps
        rows[algo] = {s: n / t for s, t in seconds.items()}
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

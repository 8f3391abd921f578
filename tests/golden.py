"""The golden guard: a short training run of every named variant and built-in algorithm, recorded once,
so that a change meant to leave behaviour alone (a refactor) can show that it did.

    .venv/bin/python -m tests.golden            # rewrite tests/golden.json on this machine

Each run is one epoch after exploration at the ``smoke`` preset with 60 updates, on the numpy grid (the
discrete grid for the DQN family) and, for the continuous-action variants, on ``PointMaze_UMaze-v3``
with HER. What is kept: every number of ``metrics.jsonl`` but the timings and the value diagnostics'
buckets (their errors are kept). ``tests/test_golden.py`` retrains and compares: bit for bit on the CPU
model that made the file, and on another (whose matrix kernels round differently) the losses of the one
epoch within 5%.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

GOLDEN = Path(__file__).with_name("golden.json")
TIMING = ("wall_seconds", "steps_per_second", "updates_per_second")
SETTINGS = ["epochs=1", "updates_per_epoch=60", "tensorboard=false", "generator_init_steps=20",
            "detour_set_pairs=0"]


#: the collection rules (:mod:`coe_mj.training.behaviour`), no named variant's, all on at once
RULES = {"ddpg-collection-rules": ("ddpg", ["planner=landmarks", "planner_collect=true",
                                            "random_action_prob=0.3", "stall_escape_steps=10",
                                            "stall_window=5", "stall_distance=0.5"])}


def cases() -> list[tuple[str, str]]:
    """(variant, env) for every named variant and every built-in algorithm, and :data:`RULES` in the
    U-maze."""
    from agents import BUILTIN
    from coe_mj.training.variants import VARIANTS

    names = list(VARIANTS) + [a for a in BUILTIN if a not in VARIANTS]
    out = []
    for v in names:
        algo = VARIANTS[v][0] if v in VARIANTS else v
        discrete = BUILTIN[algo][1]
        out.append((v, "coe_mj/ContinuousGridDiscrete-v0" if discrete else "coe_mj/ContinuousGrid-v0"))
        if not discrete:
            out.append((v, "PointMaze_UMaze-v3"))
    return out + [(v, "PointMaze_UMaze-v3") for v in RULES]


def run_case(variant: str, env: str) -> list[dict]:
    """The case's metrics rows, without timings."""
    from coe_mj.training.config import apply_overrides, preset_config
    from coe_mj.training.trainer import train
    from coe_mj.training.variants import VARIANTS

    algo, overrides = {**VARIANTS, **RULES}.get(variant, (variant, []))
    her = ["her=future"] if env.startswith("PointMaze") else []
    cfg = apply_overrides(preset_config("smoke", env=env, algo=algo), [*her, *overrides, *SETTINGS])
    if cfg.coe.subgoals != "generator" and cfg.her == "none":  # in-sample subgoals need relabelling
        cfg = apply_overrides(cfg, ["her=future"])
    from unittest import mock

    with tempfile.TemporaryDirectory() as d, mock.patch("coe_mj.training.plots.plot_learning_curve"):
        train(cfg, Path(d) / "run")  # the learning curve's picture left out: half a smoke run's time
        rows = [json.loads(line) for line in (Path(d) / "run" / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING and "_seconds" not in k} for r in rows]


def main() -> int:
    import torch

    from coe_mj.artifacts import atomic_write_json, cpu_model, provenance

    torch.set_num_threads(1)
    runs = {f"{v} on {e}": run_case(v, e) for v, e in cases()}
    atomic_write_json(GOLDEN, {"cpu_model": cpu_model(), "settings": SETTINGS, "runs": runs, **provenance()})
    print(f"wrote {GOLDEN} ({len(runs)} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

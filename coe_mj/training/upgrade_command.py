"""Rewrite a checkpoint.pt written before checkpoint format 2 (which pickled numpy arrays) as format 2,
which holds data only and loads without unpickling code. Reading the old file unpickles it, which runs
any code a crafted file carries: do it only for checkpoints you made yourself.

    .venv/bin/coe-mj upgrade-checkpoint runs/old-run --trusted
"""

from __future__ import annotations

import argparse
from pathlib import Path

from coe_base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj upgrade-checkpoint``."""
    p.add_argument("path", type=Path, help="a run folder or its checkpoint.pt")
    p.add_argument("--trusted", action="store_true",
                   help="required: you made this file yourself (reading it can run code it carries)")


def run(args: argparse.Namespace) -> int:
    """``coe-mj upgrade-checkpoint``: refuses without ``--trusted``."""
    from coe_mj.training.checkpoint import upgrade_checkpoint

    if not args.trusted:
        raise ConfigError("upgrade-checkpoint unpickles the old file, which runs any code it carries; add "
                          "--trusted if you made it yourself")
    print(f"upgraded {upgrade_checkpoint(args.path)} to checkpoint format 2")
    return 0

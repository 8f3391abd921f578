"""Run Bellman VI and COE-VI to convergence on a gridworld board, check both against BFS distances,
and print the paper's Table 1 for start-goal pairs grouped by distance (paper §4.2, §6.1).

    .venv/bin/coe-mj tabular --size 50 --seed 0
    .venv/bin/coe-mj tabular --layout serpentine --size 31 --frames runs/frames
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from coe_base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``coe-mj tabular``."""
    board = p.add_argument_group("board (a random board unless --board or --layout serpentine)")
    board.add_argument("--size", type=int, default=50, help="board side n for an n×n board (default 50)")
    board.add_argument("--wall-prob", type=float, default=0.3,
                       help="probability that a cell is a wall on a random board, in [0, 1) (default 0.3)")
    board.add_argument("--seed", type=int, default=0, help="seed of the random board and pair sample")
    board.add_argument("--layout", choices=("random", "serpentine"), default="random",
                       help="'serpentine': one long snaking corridor of side --size (distances ≈ size²/2)")
    board.add_argument("--board", type=Path, help="read the board from a text file ('#' wall, '.' floor)")
    p.add_argument("--gamma", type=float, default=0.99,
                   help="discount γ in (0, 1); values are γ^distance (default 0.99)")
    p.add_argument("--distances", type=str, default=None,
                   help="comma-separated distances for the rows (default: 2,10,25,50 and the longer "
                        "ones among 100,250,500,1000,2500,5000,10000 that the board has)")
    p.add_argument("--pairs-per-distance", type=int, default=200,
                   help="start-goal pairs sampled per distance row (default 200)")
    p.add_argument("--vi-init", choices=("zero", "grounded"), default="zero",
                   help="Bellman VI start: 'zero' (textbook, V=0 but V(g,g)=1: d sweeps, as Table 1) or "
                        "'grounded' (Algorithm 1's init: d-1 sweeps). COE-VI always starts grounded.")
    p.add_argument("--device", default="auto", help="torch device: auto (CUDA if present), cpu, cuda")
    p.add_argument("--json", type=Path, help="write the results as JSON here")
    p.add_argument("--frames", type=Path,
                   help="write V(·,g) after each sweep as PNGs and an animated GIF into this folder")
    p.add_argument("--frame-goal", type=str, default=None,
                   help="goal cell 'row,col' for --frames (default: an end of the longest shortest path)")


def _board_from_args(args: argparse.Namespace):
    from coe_mj.tabular import boards

    if args.board is not None:
        return boards.load_board(args.board)
    if args.layout == "serpentine":
        return boards.serpentine_board(args.size)
    return boards.random_board(args.size, args.wall_prob, args.seed)


def _frame_goal(board, text: str | None, dist) -> int:
    import numpy as np

    if text is None:
        return int(np.unravel_index(np.argmax(dist), dist.shape)[1])
    try:
        r, c = (int(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"--frame-goal must be 'row,col', got {text!r}") from None
    h, w = board.shape
    if not (0 <= r < h and 0 <= c < w) or board.walls[r, c]:
        raise ConfigError(f"--frame-goal {text!r} is not a floor cell of the {h}x{w} board")
    return int(board.state_index()[r, c])


def run(args: argparse.Namespace) -> int:
    """``coe-mj tabular``: bad input raises :class:`ConfigError` (one line, exit 2)."""
    from coe_mj.artifacts import atomic_write_json, provenance
    from coe_mj.tabular.boards import bfs_distances
    from coe_mj.tabular.table1 import format_table, parse_distances, run_table1

    if not (0.0 < args.gamma < 1.0):
        raise ConfigError(f"--gamma must be in (0, 1), got {args.gamma}")
    if args.board is None and args.size >= 2:  # before the board itself is drawn: it is size² cells
        from coe_mj.tabular.table1 import check_table_budget, estimated_floor_cells

        check_table_budget(estimated_floor_cells(args.size, args.layout, args.wall_prob),
                           f"a {args.size}x{args.size} {args.layout} board")
    board = _board_from_args(args)
    distances = parse_distances(args.distances) if args.distances else None
    goal = _frame_goal(board, args.frame_goal, bfs_distances(board)) if args.frames else None
    result = run_table1(board, distances=distances, pairs_per_distance=args.pairs_per_distance,
                        seed=args.seed, device=args.device, vi_init=args.vi_init, frame_goal=goal,
                        progress=sys.stderr.isatty())
    columns = result.pop("_columns", None)
    result["gamma"] = args.gamma
    print(format_table(result))
    if args.json:
        atomic_write_json(args.json, {**result, **provenance()})
        print(f"wrote {args.json}")
    if args.frames and columns is not None:
        from coe_mj.tabular.frames import write_propagation_frames

        paths = write_propagation_frames(board, columns, goal, args.gamma, args.frames)
        print(f"wrote {len(paths)} frames and {args.frames / 'propagation.gif'}")
    return 0

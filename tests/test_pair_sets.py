"""The around-the-wall set (every pair must go around a wall by the cell graph) and the maze oracle
(the ceiling: it reaches every pair)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from coe_mj.cli import main
from coe_mj.training.trainer import fixed_set_metrics, run_fixed_set
from envs.adapter import make_adapter
from envs.oracle import MazeOracle
from envs.pair_sets import cell_graph, detour_cell_pairs, detour_pairs


@pytest.fixture(scope="module")
def umaze():
    return make_adapter("PointMaze_UMaze-v3")


def test_cell_distances_are_breadth_first_moves(umaze):
    grid, dist = cell_graph(umaze)
    assert len(grid) == len(umaze.free_cells) == 7  # the U-maze's free cells
    assert (np.diag(dist) == 0).all() and (dist >= 0).all()
    manhattan = np.abs(grid[:, None] - grid[None]).sum(-1)
    assert (dist >= manhattan).all()  # a path of side moves is never shorter than Manhattan
    adjacent = manhattan == 1
    assert (dist[adjacent] == 1).all()


def test_every_pair_of_the_set_must_go_around_a_wall(umaze):
    grid, dist = cell_graph(umaze)
    manhattan = np.abs(grid[:, None] - grid[None]).sum(-1)
    pairs = detour_cell_pairs(umaze)
    assert len(pairs) and all(dist[i, j] > manhattan[i, j] for i, j in pairs)
    starts, goals = detour_pairs(umaze, 100)
    assert starts.shape == goals.shape == (100, 2)
    # each position lies within a quarter cell of a free cell's centre, and that cell pair is a detour one
    cells = umaze.free_cells
    si = np.argmin(np.linalg.norm(starts[:, None] - cells[None], axis=-1), axis=1)
    gi = np.argmin(np.linalg.norm(goals[:, None] - cells[None], axis=-1), axis=1)
    assert (np.abs(starts - cells[si]) <= 0.25 * umaze.cell_size + 1e-9).all()
    assert all(dist[i, j] > manhattan[i, j] for i, j in zip(si, gi, strict=True))
    again = detour_pairs(umaze, 100)
    assert np.array_equal(again[0], starts) and np.array_equal(again[1], goals)  # fixed by its seed


def test_placed_pairs_start_where_the_set_says(umaze):
    starts, goals = detour_pairs(umaze, 6)
    batch = umaze.make_batch(6)
    success, s, g = run_fixed_set(umaze, batch, lambda st, gl: np.zeros((len(st), 2)), pairs=(starts, goals))
    assert np.allclose(s[:, :2], starts) and np.allclose(s[:, 2:], 0) and np.allclose(g, goals)
    assert not success.any()  # a ball at rest that never moves reaches no goal around a wall


def test_the_oracle_reaches_every_pair_of_the_fixed_and_the_around_the_wall_sets(umaze):
    oracle = MazeOracle(umaze)
    fixed, _ = fixed_set_metrics(umaze, umaze.make_batch(50), oracle, None)
    walled, _ = fixed_set_metrics(umaze, umaze.make_batch(100), oracle, None, pairs=detour_pairs(umaze, 100))
    assert fixed["eval_success_rate"] == 1.0 and walled["eval_success_rate"] == 1.0
    a = oracle(np.array([[0.0, 0.0, 0.0, 0.0]]), np.array([[100.0, 0.0]]))
    assert (np.abs(a) <= 1.0).all()  # the action box


def test_evaluate_scores_the_oracle_on_the_around_the_wall_set(tmp_path, capsys):
    out = tmp_path / "oracle.json"
    assert main(["evaluate", "--env", "PointMaze_UMaze-v3", "--policy", "oracle", "--pairs", "detour",
                 "--episodes", "20", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["kind"] == "oracle" and d["pairs"] == "detour" and d["episodes"] == 20
    assert d["eval_success_rate"] == 1.0 and d["straight_push"]["eval_success_rate"] < 1.0
    assert "around-the-wall set" in capsys.readouterr().out


def test_the_oracle_off_a_maze_is_one_line(capsys):
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", "oracle"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "oracle" in err and "maze" in err

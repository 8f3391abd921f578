import numpy as np
import pytest

from coe_base.errors import ConfigError
from coe_mj.tabular.boards import (
    UNREACHABLE,
    bfs_distances,
    load_board,
    parse_board,
    random_board,
    serpentine_board,
)


def test_moves_into_walls_and_off_the_board_stay_put():
    b = parse_board("..#\n.#.\n")
    idx = b.state_index()
    s = idx[0, 1]  # up: off board, down: wall, left: (0,0), right: wall
    assert list(b.transitions[s]) == [s, s, idx[0, 0], s]
    iso = idx[1, 2]  # isolated cell: every move stays
    assert list(b.transitions[iso]) == [iso] * 4


def test_bfs_distances_on_a_known_board():
    b = parse_board("...\n##.\n...\n")
    idx = b.state_index()
    d = bfs_distances(b)
    assert d[idx[0, 0], idx[2, 0]] == 6
    assert d[idx[2, 0], idx[0, 0]] == 6
    assert (np.diag(d) == 0).all()
    b2 = parse_board(".#.\n")
    assert bfs_distances(b2)[0, 1] == UNREACHABLE


def test_random_board_is_seeded_and_has_the_wall_rate():
    a, b = random_board(50, 0.3, 7), random_board(50, 0.3, 7)
    assert np.array_equal(a.walls, b.walls)
    assert not np.array_equal(a.walls, random_board(50, 0.3, 8).walls)
    assert abs(a.walls.mean() - 0.3) < 0.03


def test_serpentine_has_a_distance_above_1000():
    b = serpentine_board(45)
    assert bfs_distances(b).max() > 1000


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty"),
        ("..\n.x\n", "character 'x'"),
        ("...\n..\n", "ragged rows: line 2 has 2 cells"),
        ("##\n##\n", "no floor"),
    ],
)
def test_bad_board_text(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_board(text)


def test_missing_board_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_board(tmp_path / "nope.txt")


def test_board_file_round_trip(tmp_path):
    b = random_board(9, 0.3, 1)
    path = tmp_path / "b.txt"
    path.write_text(b.to_text())
    assert np.array_equal(load_board(path).walls, b.walls)


@pytest.mark.parametrize("size, p", [(1, 0.3), (10, -0.1), (10, 1.0)])
def test_bad_random_board_arguments(size, p):
    with pytest.raises(ConfigError):
        random_board(size, p, 0)

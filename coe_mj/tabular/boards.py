"""Tabular gridworld boards (paper §6.1) and their exact shortest-path distances.

A board is a 2-D array of cells, ``True`` for a wall. The states are the floor cells; there are four
moves (up, down, left, right) and a move into a wall or off the board leaves the agent where it is.
The exact answer every tabular test compares against is the BFS distance ``d(s, g)``:
the optimal value is ``V*(s, g) = γ^d(s, g)`` (paper §4.1, proof of Lemma 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coe_base.errors import ConfigError

#: Row/column offsets of the four moves, in the fixed order used for greedy tie-breaking.
MOVES: tuple[tuple[int, int], ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))
MOVE_NAMES: tuple[str, ...] = ("up", "down", "left", "right")
WALL, FLOOR = "#", "."


@dataclass(frozen=True)
class Board:
    """A gridworld board and its transition table.

    Attributes:
        walls: (H, W) bool array, ``True`` where a cell is a wall.
        cells: (N, 2) int array, the (row, col) of each floor cell; state ``i`` is ``cells[i]``.
        transitions: (N, 4) int array, ``T(s, a)``: the state reached from ``s`` by move ``a``.
        name: a short description (how the board was made).
    """

    walls: np.ndarray
    cells: np.ndarray
    transitions: np.ndarray
    name: str

    @property
    def n_states(self) -> int:
        return len(self.cells)

    @property
    def shape(self) -> tuple[int, int]:
        return self.walls.shape  # type: ignore[return-value]

    def state_index(self) -> np.ndarray:
        """(H, W) int array: the state of each cell, ``-1`` on walls."""
        index = np.full(self.walls.shape, -1, dtype=np.int64)
        index[self.cells[:, 0], self.cells[:, 1]] = np.arange(self.n_states)
        return index

    def to_text(self) -> str:
        return "\n".join("".join(WALL if w else FLOOR for w in row) for row in self.walls) + "\n"


def board_from_walls(walls: np.ndarray, name: str = "board") -> Board:
    """Build the states and the transition table of a wall layout."""
    walls = np.asarray(walls, dtype=bool)
    if walls.ndim != 2 or min(walls.shape) < 1:
        raise ConfigError(f"a board must be a non-empty 2-D grid, got shape {walls.shape}")
    cells = np.argwhere(~walls)
    if len(cells) == 0:
        raise ConfigError(f"board {name!r} has no floor cell ('{FLOOR}')")
    h, w = walls.shape
    index = np.full(walls.shape, -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
    transitions = np.empty((len(cells), len(MOVES)), dtype=np.int64)
    for a, (dr, dc) in enumerate(MOVES):
        r, c = cells[:, 0] + dr, cells[:, 1] + dc
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        target = np.full(len(cells), -1, dtype=np.int64)
        target[inside] = index[r[inside], c[inside]]
        transitions[:, a] = np.where(target >= 0, target, np.arange(len(cells)))
    return Board(walls=walls, cells=cells, transitions=transitions, name=name)


def random_board(size: int, wall_prob: float, seed: int) -> Board:
    """An ``size``×``size`` board where each cell is a wall with probability ``wall_prob``
    (the paper: 50×50, p = 0.3), drawn from ``numpy.random.default_rng(seed)``."""
    check_size(size)
    if not (0.0 <= wall_prob < 1.0):
        raise ConfigError(f"wall probability must be in [0, 1), got {wall_prob}")
    rng = np.random.default_rng(seed)
    walls = rng.random((size, size)) < wall_prob
    if walls.all():
        raise ConfigError(f"the random {size}x{size} board with p={wall_prob}, seed={seed} has no floor")
    return board_from_walls(walls, name=f"random {size}x{size} p={wall_prob} seed={seed}")


def serpentine_board(size: int) -> Board:
    """A one-cell-wide corridor that snakes through an ``size``×``size`` board: floor rows joined by a
    gap at alternating ends of the wall rows between them. Its two ends are about ``size²/2`` moves
    apart (1,057 on a 45×45 board), so long distances are measured, not only derived."""
    check_size(size)
    walls = np.zeros((size, size), dtype=bool)
    for r in range(1, size, 2):
        walls[r, :] = True
        gap = size - 1 if (r // 2) % 2 == 0 else 0
        walls[r, gap] = False
    return board_from_walls(walls, name=f"serpentine {size}x{size}")


def check_size(size: int) -> None:
    if not isinstance(size, (int, np.integer)) or size < 2:
        raise ConfigError(f"board size must be an integer >= 2, got {size!r}")


def parse_board(text: str, name: str = "board") -> Board:
    """Read a board from text: ``#`` a wall, ``.`` floor, one row per line, all rows the same length."""
    lines = [line.rstrip("\r") for line in text.split("\n")]
    while lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise ConfigError(f"board {name!r} is empty")
    width = len(lines[0])
    for i, line in enumerate(lines, start=1):
        bad = next((ch for ch in line if ch not in (WALL, FLOOR)), None)
        if bad is not None:
            raise ConfigError(
                f"board {name!r} line {i} column {line.index(bad) + 1}: character {bad!r} is not allowed "
                f"(use '{WALL}' for a wall and '{FLOOR}' for floor)"
            )
        if len(line) != width:
            raise ConfigError(
                f"board {name!r} has ragged rows: line {i} has {len(line)} cells, line 1 has {width}"
            )
    if width == 0:
        raise ConfigError(f"board {name!r} has an empty first row")
    walls = np.array([[ch == WALL for ch in line] for line in lines], dtype=bool)
    return board_from_walls(walls, name=name)


def load_board(path: str | Path) -> Board:
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"board file {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"board file {str(path)!r} is not a regular file (a board is a text file: "
                          f"'#' wall, '.' floor)")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"board file {str(path)!r} cannot be read as text: {e}") from None
    return parse_board(text, name=str(path))


#: Sentinel for "unreachable" in the int64 distance matrices of this module.
UNREACHABLE = -1


def bfs_distances(board: Board) -> np.ndarray:
    """All-pairs shortest-path distances ``d(s, g)`` as an (N, N) int64 array, ``UNREACHABLE`` (-1)
    where ``g`` cannot be reached from ``s``. Computed by scipy's breadth-first search on the move
    graph, independently of the value-iteration code it checks."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    n = board.n_states
    src = np.repeat(np.arange(n), board.transitions.shape[1])
    dst = board.transitions.reshape(-1)
    keep = src != dst
    graph = csr_matrix((np.ones(keep.sum()), (src[keep], dst[keep])), shape=(n, n))
    dist = shortest_path(graph, method="D", directed=True, unweighted=True)
    out = np.full((n, n), UNREACHABLE, dtype=np.int64)
    finite = np.isfinite(dist)
    out[finite] = dist[finite].astype(np.int64)
    return out

"""Ground-truth distances: the closed form against brute force and against the env itself, symmetry,
the triangle inequality, maze paths never shorter than the straight line and longer exactly where a
wall is in the way, and the PointMaze bound never beaten by the real ball."""

import numpy as np
import pytest

from envs.adapter import make_adapter
from envs.distances import MazeGeodesic, box_steps


def brute_box_steps(delta, radius, max_step=1.0):
    """Smallest n whose square p ± n·max_step comes within radius of the goal, by trying n = 0, 1, ..."""
    out = []
    for d in np.abs(delta):
        n = 0
        while np.linalg.norm(np.maximum(d - n * max_step, 0.0)) >= radius:
            n += 1
        out.append(n)
    return np.array(out)


def test_box_steps_equals_brute_force():
    rng = np.random.default_rng(0)
    delta = np.concatenate([rng.uniform(-40, 40, size=(3000, 2)),
                            rng.integers(-10, 11, size=(300, 2)) * 0.5,  # ties on the half grid
                            rng.uniform(-1, 1, size=(300, 2))])
    for radius, step in ((0.5, 1.0), (0.45, 1.0), (0.5, 0.3), (2.0, 1.0)):
        np.testing.assert_array_equal(box_steps(delta, radius, step), brute_box_steps(delta, radius, step))


def test_box_steps_is_symmetric_and_zero_inside_the_radius():
    rng = np.random.default_rng(1)
    p, g = rng.uniform(-20, 20, size=(2, 500, 2))
    np.testing.assert_array_equal(box_steps(g - p, 0.5), box_steps(p - g, 0.5))
    assert box_steps(np.array([[0.3, 0.3]]), 0.5)[0] == 0
    assert box_steps(np.array([[0.5, 0.0]]), 0.5)[0] == 1  # success is strict: < 0.5


def test_noise_free_grid_reaches_the_goal_in_exactly_the_true_steps():
    """On the numpy grid without noise, moving each axis straight at the goal (clip(g − p, −1, 1))
    realises the bound: success at exactly ``true_steps`` steps, never earlier."""
    adapter = make_adapter("coe_mj/ContinuousGrid-v0", {"noise_std": 0.0})
    env = adapter.make_env()
    rng = np.random.default_rng(2)
    for _ in range(40):
        start, goal = rng.uniform(-20, 20, size=(2, 2))
        obs, _ = env.reset(options={"start": start, "goal": goal})
        d = int(adapter.true_steps(start[None], goal[None])[0])
        steps, term, trunc = 0, False, False
        while not (term or trunc):
            obs, _, term, trunc, _ = env.step(np.clip(goal - obs["observation"], -1, 1))
            steps += 1
        assert term == (d <= 50), (start, goal, d, steps)
        if term:
            assert steps == d, (start, goal, d, steps)


@pytest.fixture(scope="module")
def umaze():
    return make_adapter("PointMaze_UMaze-v3")


def test_umaze_geodesic_around_the_inner_wall(umaze):
    # (-1, 1) to (-1, -1): the inner wall spans x in [-2.5, 0.5] at y in [-0.5, 0.5]; around its end
    # at x = 0.5 the path bends at (0.5, 0.5) and (0.5, -0.5)
    expected = 2 * np.hypot(1.5, 0.5) + 1.0
    got = umaze.path_length(np.array([[-1.0, 1.0]]), np.array([[-1.0, -1.0]]))[0]
    assert got == pytest.approx(expected, abs=1e-4)
    assert umaze.detour(np.array([[-1.0, 1.0]]), np.array([[-1.0, -1.0]]))[0]


def _segment_blocked(adapter, p, q, samples=400):
    lo, hi = adapter.walls
    t = np.linspace(0, 1, samples)[:, None]
    pts = p + t * (q - p)
    return bool(((pts[:, None] > lo[None] + 1e-6) & (pts[:, None] < hi[None] - 1e-6)).all(-1).any())


@pytest.mark.parametrize("env_id", ["PointMaze_UMaze-v3", "PointMaze_Medium-v3"])
def test_maze_paths_are_never_shorter_than_straight_and_longer_exactly_behind_walls(env_id):
    adapter = make_adapter(env_id)
    rng = np.random.default_rng(3)
    p, g = adapter.sample_positions(rng, 150), adapter.sample_positions(rng, 150)
    geo = adapter.path_length(p, g)
    straight = np.linalg.norm(g - p, axis=-1)
    assert np.all(geo >= straight - 1e-6)
    for i in range(len(p)):
        blocked = _segment_blocked(adapter, p[i], g[i])
        if blocked:
            assert geo[i] > straight[i], (p[i], g[i])
        else:
            assert geo[i] == pytest.approx(straight[i], abs=1e-4)
    assert any(_segment_blocked(adapter, p[i], g[i]) for i in range(len(p)))


def test_maze_geodesic_is_symmetric_and_obeys_the_triangle_inequality():
    adapter = make_adapter("PointMaze_Medium-v3")
    rng = np.random.default_rng(4)
    a, b, c = (adapter.sample_positions(rng, 60) for _ in range(3))
    ab, ba = adapter.path_length(a, b), adapter.path_length(b, a)
    np.testing.assert_allclose(ab, ba, atol=1e-6)
    assert np.all(adapter.path_length(a, c) <= ab + adapter.path_length(b, c) + 1e-6)


def test_geodesic_among_two_boxes_by_hand():
    # two unit boxes side by side form one 2x1 wall: from below its middle to above it, the path
    # must go round an end (x = -1 or 1), not through the seam at x = 0
    geo = MazeGeodesic(np.array([[-1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 1.0]]))
    got = geo(np.array([[0.0, -1.0]]), np.array([[0.0, 2.0]]))[0]
    assert got == pytest.approx(2 * np.hypot(1.0, 1.0) + 1.0, abs=1e-4)


def test_the_pointmaze_ball_never_beats_its_bound(umaze):
    """Push straight at the goal at full force from rest: success never comes before ``true_steps``."""
    env = umaze.make_env()
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        d = int(umaze.true_steps(obs["observation"][None], obs["desired_goal"][None])[0])
        t, term, trunc = 0, False, False
        while not (term or trunc):
            delta = obs["desired_goal"] - obs["achieved_goal"]
            obs, _, term, trunc, _ = env.step(delta / (np.abs(delta).max() + 1e-9))
            t += 1
        if term:
            assert t >= d, (seed, t, d)


def test_positions_inside_walls(umaze):
    pos = np.array([[-1.0, 1.0], [-1.0, 0.0], [0.5, 0.0]])  # free; inside the inner wall; on its face
    np.testing.assert_array_equal(umaze.in_wall(pos), [False, True, True])
    steps = umaze.true_steps(pos, np.array([[1.0, -1.0]] * 3))
    assert steps[0] > 0 and steps[1] == -1
    assert not make_adapter("coe_mj/ContinuousGrid-v0").in_wall(pos).any()


def test_the_path_leaves_toward_the_goal_or_the_first_corner(umaze):
    # in sight: straight at the goal; behind the inner wall: toward its corner (0.5, 0.5) first
    p = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    g = np.array([[1.0, 1.0], [-1.0, -1.0]])
    u = umaze.path_direction(p, g)
    np.testing.assert_allclose(u[0], [1.0, 0.0], atol=1e-6)
    # the corners sit 2e-6 out from the walls (MazeGeodesic.EPS)
    np.testing.assert_allclose(u[1], np.array([1.5, -0.5]) / np.hypot(1.5, 0.5), atol=1e-5)
    open_grid = make_adapter("coe_mj/ContinuousGrid-v0")
    np.testing.assert_allclose(open_grid.path_direction(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]])),
                               [[0.6, 0.8]], atol=1e-6)

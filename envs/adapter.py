"""The shared state-goal adapter: the one interface every agent talks to.

No agent reads an env's dict layout. From an observation the adapter gives the agent's state vector,
the goal and the achieved goal; it turns a goal into a state (position = goal, velocity = 0) so that
a generated subgoal can be evaluated as a state (paper §5.2); it knows the goal-space bounds (for the
Generator's tanh scaling) and the success radius; it builds the env and a batch of them.

Supported ids: ``coe_mj/ContinuousGrid-v0``, ``coe_mj/PointMassGrid-v0``, their ``…Discrete-v0``
variants (nine moves; actions are indices, ``n_actions = 9``) and gymnasium-robotics
``PointMaze_UMaze-v3``, ``PointMaze_Medium-v3``, ``PointMaze_Large-v3``, ``FetchReach-v4``,
``FetchPush-v4`` and ``AntMaze_UMaze-v5`` (:mod:`envs.robots`: families whose state is not the goal,
and what state a subgoal stands for there).

PointMaze pitfalls this adapter handles:

* By default PointMaze is a *continuing* task: reaching the goal neither terminates nor ends the
  episode, a new goal is drawn instead. The adapter makes it with ``continuing_task=False``, so
  success terminates, as in the paper's setting.
* Its success test is ``distance <= 0.45`` (the docs say 0.5): the adapter's ``success_radius`` is
  0.45 and its success test is inclusive for PointMaze (strict ``< 0.5`` for the coe-mj envs).
* Its observation is ``[x, y, vx, vy]`` while goals are ``[x, y]``: ``goal_to_state`` pads zeros.
* Its goal spaces are unbounded boxes; the adapter derives bounds from the maze map (the free cells'
  extent), which is where goals and the ball can be.
* ``gym.register_envs(gymnasium_robotics)`` must run before ``gym.make``; the adapter does it.
* Its episodes are long by registration (300 / 600 / 800 steps): ``max_episode_steps`` reports them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the coe-mj ids)
from coe_base.errors import ConfigError
from envs.distances import maze_walls
from envs.goal_task import GoalTaskSpec
from envs.robots import ANTMAZE_IDS, FETCH_IDS, ROBOT_IDS

POINTMAZE_IDS = ("PointMaze_UMaze-v3", "PointMaze_Medium-v3", "PointMaze_Large-v3")
SUPPORTED_IDS = (*envs.ENV_IDS, *envs.DISCRETE_IDS, *POINTMAZE_IDS, *ROBOT_IDS)
POINTMAZE_RADIUS = 0.45


@dataclass
class StateGoalAdapter:
    """One env family seen as states, goals and actions (all arrays with leading batch dims).

    Attributes:
        env_id: the Gymnasium id.
        state_dim, goal_dim, action_dim: vector sizes.
        velocity_dims: how many zero velocity components :meth:`goal_to_state` appends.
        goal_low, goal_high: the goal-space box (Generator outputs are scaled into it).
        action_low, action_high: the action box.
        success_radius: the success distance.
        inclusive: success is ``distance <= radius`` (PointMaze) rather than ``< radius``.
        max_episode_steps: the time limit of the registration.
        velocity_scale: typical speed, used to scale velocity inputs of networks.
        n_actions: the number of discrete actions, or 0 for a continuous action box.
    """

    env_id: str
    state_dim: int
    goal_dim: int
    action_dim: int
    velocity_dims: int
    goal_low: np.ndarray
    goal_high: np.ndarray
    action_low: np.ndarray
    action_high: np.ndarray
    success_radius: float
    inclusive: bool
    max_episode_steps: int
    velocity_scale: float = 1.0
    n_actions: int = 0
    make_kwargs: dict[str, Any] = field(default_factory=dict)
    _batch_factory: Callable[[int], Any] | None = None
    step_length: float = 1.0
    """The most the position can move in one env step (noise ignored): the unit of
    :meth:`true_steps`."""
    ramp_steps: float = 0.0
    """Steps a start at rest needs to reach top speed: step ``i`` from rest moves at most
    ``step_length · min(1, i / ramp_steps)`` (0: top speed at once)."""
    free_cells: np.ndarray | None = None
    """PointMaze: centres of the free cells, where starts and goals are drawn."""
    cell_size: float = 1.0
    walls: tuple[np.ndarray, np.ndarray] | None = None
    """PointMaze: the wall blocks as boxes ``(lo, hi)``; None for the open grids."""
    _geodesic: Any = None
    goal_start: int = 0
    """Index of the goal (the achieved-goal part) inside the state: 3 for FetchPush (the object)."""
    prepend_achieved: bool = False
    """The state is ``[achieved_goal, observation]`` (AntMaze, whose observation leaves out x, y)."""
    rest_state: np.ndarray | None = None
    """A template state at rest for :meth:`goal_to_state` (the robot families); None: goal + zeros."""
    state_center: np.ndarray | None = None
    state_scale: np.ndarray | None = None
    """Fixed input scaling of states (the robot families, :func:`envs.robots.measured`); None: from the
    goal box and ``velocity_scale``."""
    has_truth: bool = True
    """Whether :meth:`true_steps` and :meth:`reach_steps` exist (not on FetchPush, AntMaze)."""

    # ---- observations -------------------------------------------------------------------------
    def state(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        s = np.asarray(obs["observation"], dtype=np.float64)
        if self.prepend_achieved:
            return np.concatenate([np.asarray(obs["achieved_goal"], dtype=np.float64), s], axis=-1)
        return s

    def goal(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(obs["desired_goal"], dtype=np.float64)

    def achieved(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(obs["achieved_goal"], dtype=np.float64)

    def state_to_goal(self, state: np.ndarray) -> np.ndarray:
        """The goal a state achieves: its position part, ``goal_dim`` entries from ``goal_start`` (any
        leading dims); for an observation's own state this is its ``achieved_goal``."""
        return state[..., self.goal_start: self.goal_start + self.goal_dim]

    def goal_to_state(self, goal: np.ndarray, toward: np.ndarray | None = None) -> np.ndarray:
        """A goal as a state: position = goal, velocity = 0 (numpy or torch, any leading dims). The
        robot families fill the rest from :attr:`rest_state` (:func:`envs.robots.robot_goal_to_state`;
        ``toward``, the goal pursued, places FetchPush's gripper behind the object)."""
        if self.rest_state is not None:
            from envs.robots import robot_goal_to_state

            return robot_goal_to_state(self.env_id, self.rest_state, goal, toward)
        if self.velocity_dims == 0:
            return goal
        if isinstance(goal, np.ndarray):
            pad = np.zeros((*goal.shape[:-1], self.velocity_dims), dtype=goal.dtype)
            return np.concatenate([goal, pad], axis=-1)
        import torch

        pad = torch.zeros((*goal.shape[:-1], self.velocity_dims), dtype=goal.dtype, device=goal.device)
        return torch.cat([goal, pad], dim=-1)

    # ---- task ---------------------------------------------------------------------------------
    def success(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(np.asarray(achieved, dtype=np.float64) - np.asarray(desired, dtype=np.float64),
                           axis=-1)
        return d <= self.success_radius if self.inclusive else d < self.success_radius

    def reward(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """The env's sparse reward, vectorised: 1.0 on success, else 0.0."""
        return self.success(achieved, desired).astype(np.float64)

    # ---- ground truth (envs.distances) ---------------------------------------------------------
    def path_length(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Shortest collision-free path length between positions (``[..., 2]``): the straight line on
        the open grids, the geodesic through the maze on PointMaze."""
        if self.walls is None:
            return np.linalg.norm(np.asarray(goal, np.float64) - np.asarray(position, np.float64), axis=-1)
        if self._geodesic is None:
            from envs.distances import MazeGeodesic

            self._geodesic = MazeGeodesic(*self.walls)
        return self._geodesic(position, goal)

    def path_direction(self, position: np.ndarray, goal: np.ndarray, h: float = 1e-4) -> np.ndarray:
        """The unit direction in which the shortest free path from ``position`` to ``goal`` leaves
        ``position`` (``[..., goal_dim]``): the straight line when nothing is in the way, else toward the
        first wall corner of the geodesic — minus the gradient of :meth:`path_length` in the position,
        by central differences of width ``h`` (the path length is smooth away from the corners and
        the goal). Zero where the position is at the goal."""
        p = np.asarray(position, np.float64)[..., : self.goal_dim]
        g = np.broadcast_to(np.asarray(goal, np.float64), p.shape)
        steps = h * np.eye(self.goal_dim)
        grad = np.stack([(self.path_length(p + e, g) - self.path_length(p - e, g)) / (2 * h) for e in steps],
                        axis=-1)
        norm = np.linalg.norm(grad, axis=-1, keepdims=True)
        return np.where(norm > 1e-9, -grad / np.maximum(norm, 1e-12), 0.0)

    def true_steps(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The fewest env steps from ``position`` to within the success radius of ``goal``, the
        ground truth ``d(s, g)`` of ``V* = γ^d`` (a lower bound; :mod:`envs.distances` says how
        each family computes it and where it is exact); ``-1`` where no free path joins them (a
        position inside a wall)."""
        self.check_truth("true distances")
        position = np.asarray(position, np.float64)[..., : self.goal_dim]
        goal = np.asarray(goal, np.float64)
        if self.walls is None:
            from envs.distances import box_steps, cube_steps

            steps = box_steps if self.goal_dim == 2 else cube_steps
            return steps(goal - position, self.success_radius, self.step_length, strict=not self.inclusive)
        left = np.maximum(self.path_length(position, goal) - self.success_radius, 0.0)
        reachable = np.isfinite(left)
        return np.where(reachable, self.path_steps(np.where(reachable, left, 0.0)), -1)

    def path_steps(self, length: np.ndarray) -> np.ndarray:
        """PointMaze: the fewest steps from rest to cover a path of ``length`` (the top speed is
        ``step_length`` per step, reached over ``ramp_steps`` steps of growing speed)."""
        length = np.asarray(length, np.float64)
        if self.ramp_steps <= 0:
            return np.ceil(length / self.step_length - 1e-9).astype(np.int64)
        n = int(np.ceil(length.max(initial=0.0) / self.step_length + self.ramp_steps)) + 2
        reach = np.concatenate([[0.0], np.cumsum(
            self.step_length * np.minimum(1.0, np.arange(1, n + 1) / self.ramp_steps))])
        return np.searchsorted(reach, length - 1e-9, side="left").astype(np.int64)

    def reach_steps(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """A speed limit, and nothing more: the straight-line distance to within the success radius
        over the most a step can cover (``step_length`` per axis, so ``√k·step_length`` for a
        k-dimensional goal), whatever the walls and the velocity. A lower bound on the true steps on
        every family, loose around walls and off the diagonals; it uses no map."""
        self.check_truth("a speed limit")
        position = np.asarray(position, np.float64)[..., : self.goal_dim]
        left = np.maximum(np.linalg.norm(np.asarray(goal, np.float64) - position, axis=-1)
                          - self.success_radius, 0.0)
        return np.ceil(left / (np.sqrt(self.goal_dim) * self.step_length) - 1e-9).astype(np.int64)

    @property
    def junction_steps(self) -> float:
        """What a junction of two legs at a subgoal can skip, in env steps: the first leg ends anywhere
        within the success radius of the subgoal, the second starts from the subgoal itself, and the
        radius takes at least this many steps at top speed (``junction=radius``): the radius over the
        most a step covers — ``step_length`` along a maze path (6.1 in PointMaze), ``√k·step_length``
        diagonally on the per-axis grids (0.35) and FetchReach (0.58). From rest the ball covers the
        radius more slowly still (up to ~16 steps in PointMaze), so this is the least a skip costs."""
        self.check_truth("the junction cost")
        per_step = self.step_length if self.walls is not None else np.sqrt(self.goal_dim) * self.step_length
        return float(self.success_radius / per_step)

    def check_truth(self, what: str) -> None:
        """A clear error where the family has no ground truth (FetchPush, AntMaze)."""
        if not self.has_truth:
            raise ConfigError(f"{self.env_id} has no ground-truth distance ({what}: value_diagnostics and "
                              "target_cap=speed need one; envs/robots.py says why); set "
                              "value_diagnostics=false and target_cap=none")

    @property
    def action_moves_goal(self) -> bool:
        """Whether an action is a move of the achieved goal, so that :meth:`straight_action` exists
        (not on FetchPush, AntMaze, the discrete grids)."""
        return self.env_id == "FetchReach-v4" or (self.rest_state is None and not self.n_actions)

    def straight_action(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray | None:
        """A policy that learns nothing: push the achieved goal straight at the goal at full speed
        (the no-learning reference of compare_her); None where not :attr:`action_moves_goal`."""
        if not self.action_moves_goal:
            return None
        delta = goals - self.state_to_goal(states)
        if self.env_id == "FetchReach-v4":  # the mocap moves step_length per unit of action
            move = np.clip(delta / self.step_length, -1.0, 1.0)
            return np.concatenate([move, np.zeros((*move.shape[:-1], 1))], axis=-1)
        return np.clip(delta, self.action_low, self.action_high)

    def in_wall(self, position: np.ndarray) -> np.ndarray:
        """Positions inside (or on the face of) a wall block; always False on the open grids."""
        position = np.asarray(position, np.float64)[..., : self.goal_dim]
        if self.walls is None:
            return np.zeros(position.shape[:-1], dtype=bool)
        from envs.distances import MazeGeodesic

        lo, hi = self.walls[0] - MazeGeodesic.EPS, self.walls[1] + MazeGeodesic.EPS
        return ((position[..., None, :] > lo) & (position[..., None, :] < hi)).all(-1).any(-1)

    def detour(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Pairs that must go around a wall: the free path is longer than the straight line by more
        than half a cell (always False on the open grids)."""
        position = np.asarray(position, np.float64)[..., : self.goal_dim]
        straight = np.linalg.norm(np.asarray(goal, np.float64) - position, axis=-1)
        if self.walls is None:
            return np.zeros(straight.shape, dtype=bool)
        return self.path_length(position, goal) > straight + 0.5 * self.cell_size

    def sample_positions(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` positions from the env's own start/goal distribution: uniform over the square on
        the grids; a free cell's centre plus uniform noise of ±¼ cell on PointMaze (as its reset)."""
        if self.free_cells is None:
            return rng.uniform(self.goal_low, self.goal_high, size=(n, self.goal_dim))
        cells = self.free_cells[rng.integers(len(self.free_cells), size=n)]
        return cells + rng.uniform(-0.25, 0.25, size=(n, 2)) * self.cell_size

    # ---- construction -------------------------------------------------------------------------
    def make_env(self, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
        """The env (gym.make with the adapter's kwargs). The robot families terminate on success unless
        ``episodic=False`` (their native never-terminal task, as SB3's users run Fetch)."""
        if self.env_id in ROBOT_IDS:
            from envs.robots import TerminateOnSuccess, make_raw

            episodic = kwargs.pop("episodic", True)
            env = make_raw(self.env_id, render_mode=render_mode, **{**self.make_kwargs, **kwargs})
            if episodic:
                env = TerminateOnSuccess(env)
            if self.env_id in FETCH_IDS:
                return SubgoalMarker(env, lift=0.0, size=0.03)
            return SubgoalMarker(env, lift=0.5)
        env = gym.make(self.env_id, render_mode=render_mode, **{**self.make_kwargs, **kwargs})
        if self.env_id in POINTMAZE_IDS:
            env = SubgoalMarker(env, lift=0.3)
        return env

    def make_batch(self, num_envs: int):
        """A batch of episodes stepped as arrays (``reset(seed)``, same-step autoreset ``step``)."""
        if self._batch_factory is not None:
            return self._batch_factory(num_envs)
        return SerialBatch([self.make_env() for _ in range(num_envs)])

    def set_subgoal(self, env: gym.Env, subgoal: np.ndarray | None) -> None:
        """Draw ``subgoal`` in the env's next rendered frames (None hides it)."""
        target = env
        while not hasattr(target, "set_subgoal") and hasattr(target, "env"):
            target = target.env
        if hasattr(target, "set_subgoal"):
            target.set_subgoal(subgoal)


def mujoco_renderer(env: gym.Env):
    """The gymnasium ``MujocoRenderer`` behind a gymnasium-robotics env (the maze envs keep theirs in
    the point or ant env they wrap)."""
    u = env.unwrapped
    for name in ("point_env", "ant_env"):
        if hasattr(u, name):
            return getattr(u, name).mujoco_renderer
    return u.mujoco_renderer


class SubgoalMarker(gym.Wrapper):
    """Adds :meth:`set_subgoal` to a gymnasium-robotics env: an orange sphere added to the scene at each
    render, at the subgoal (a 2-D subgoal ``lift`` above the floor; Fetch's are 3-D), of radius ``size``."""

    def __init__(self, env: gym.Env, lift: float = 0.3, size: float = 0.15):
        super().__init__(env)
        self.subgoal: np.ndarray | None = None
        self.lift = lift
        self.size = size

    def set_subgoal(self, subgoal) -> None:
        if subgoal is None:
            self.subgoal = None
            return
        subgoal = np.asarray(subgoal, dtype=np.float64).reshape(-1)
        self.subgoal = subgoal if len(subgoal) == 3 else np.array([*subgoal[:2], self.lift])

    def _renderer(self):
        return mujoco_renderer(self.env)

    def reset(self, **kwargs):
        self.subgoal = None
        return self.env.reset(**kwargs)

    def render(self):
        if self.subgoal is not None and self.env.unwrapped.render_mode == "rgb_array":
            import mujoco

            viewer = self._renderer()._get_viewer("rgb_array")
            viewer.add_marker(pos=self.subgoal, size=np.full(3, self.size),
                              rgba=np.array([0.94, 0.55, 0.08, 0.9]), type=mujoco.mjtGeom.mjGEOM_SPHERE,
                              label="")
        return self.env.render()


class SerialBatch:
    """Several gymnasium goal envs behind the batch interface of the coe-mj batches (a Python loop)."""

    def __init__(self, envs_: list[gym.Env]):
        self.envs = envs_
        self.num_envs = len(envs_)
        self._obs: list[dict[str, np.ndarray]] = []

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        self._obs = [e.reset(seed=None if seed is None else seed + i)[0] for i, e in enumerate(self.envs)]
        return _stack(self._obs)

    def step(self, actions: np.ndarray):
        finals, rewards, terms, truncs, succ = [], [], [], [], []
        for i, (env, a) in enumerate(zip(self.envs, actions, strict=True)):
            obs, r, term, trunc, info = env.step(a)
            finals.append(obs)
            rewards.append(r)
            terms.append(term)
            truncs.append(trunc)
            succ.append(bool(info.get("success", term)))
            self._obs[i] = env.reset()[0] if (term or trunc) else obs
        info = {"success": np.array(succ), "final_observation": _stack(finals)}
        return _stack(self._obs), np.array(rewards, dtype=np.float64), np.array(terms), np.array(truncs), info

    def close(self) -> None:
        for e in self.envs:
            e.close()


def _stack(obs: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([np.asarray(o[k], dtype=np.float64) for o in obs]) for k in obs[0]}


GRID_TASK_KEYS = ("half_size", "noise_std", "goal_radius", "max_episode_steps")


def _discrete_adapter(env_id: str, task: dict[str, Any]) -> StateGoalAdapter:
    from envs.discrete import MOVES, DiscreteBatch

    base = _grid_adapter(env_id.replace("Discrete", ""), task)
    factory = base._batch_factory
    return dataclasses.replace(base, env_id=env_id, action_dim=1, n_actions=len(MOVES),
                               action_low=np.zeros(1), action_high=np.full(1, len(MOVES) - 1.0),
                               _batch_factory=lambda n: DiscreteBatch(factory(n)))


def _grid_adapter(env_id: str, task: dict[str, Any]) -> StateGoalAdapter:
    bad = sorted(set(task) - set(GRID_TASK_KEYS))
    if bad:
        raise ConfigError(f"unknown env_kwargs {bad} for {env_id}; allowed: {', '.join(GRID_TASK_KEYS)}")
    spec = GoalTaskSpec(**task)
    h = np.full(2, spec.half_size)
    if env_id == "coe_mj/ContinuousGrid-v0":
        from envs.continuous_grid import ContinuousGridBatch

        state_dim, vel, factory = 2, 0, lambda n: ContinuousGridBatch(n, spec)
    else:
        from envs.point_mass import PointMassGridBatch

        state_dim, vel, factory = 4, 2, lambda n: PointMassGridBatch(n, spec)
    kwargs = {k: v for k, v in task.items() if k != "max_episode_steps"}
    return StateGoalAdapter(
        env_id=env_id, state_dim=state_dim, goal_dim=2, action_dim=2, velocity_dims=vel,
        goal_low=-h, goal_high=h.copy(), action_low=-np.ones(2), action_high=np.ones(2),
        success_radius=spec.goal_radius, inclusive=False, max_episode_steps=spec.max_episode_steps,
        velocity_scale=10.0, step_length=spec.max_action,
        make_kwargs={**kwargs, "max_episode_steps": spec.max_episode_steps},
        _batch_factory=factory,
    )


def _pointmaze_adapter(env_id: str) -> StateGoalAdapter:
    from envs.robots import import_gymnasium_robotics

    import_gymnasium_robotics()
    kwargs = {"continuing_task": False}
    env = gym.make(env_id, **kwargs)
    try:
        maze = env.unwrapped.maze
        free = np.array([maze.cell_rowcol_to_xy(np.array([i, j]))
                         for i in range(maze.map_length) for j in range(maze.map_width)
                         if maze.maze_map[i][j] != 1])
        half_cell = maze.maze_size_scaling / 2
        low, high = free.min(axis=0) - half_cell, free.max(axis=0) + half_cell
        steps = env.spec.max_episode_steps
        act = env.action_space
        walls = maze_walls(maze)
        step_length, ramp = _pointmaze_step_length(env.unwrapped.point_env)
    finally:
        env.close()
    return StateGoalAdapter(
        env_id=env_id, state_dim=4, goal_dim=2, action_dim=2, velocity_dims=2,
        goal_low=low, goal_high=high, action_low=act.low.astype(np.float64),
        action_high=act.high.astype(np.float64), success_radius=POINTMAZE_RADIUS, inclusive=True,
        max_episode_steps=int(steps), velocity_scale=5.0, make_kwargs=kwargs,
        step_length=step_length, ramp_steps=ramp, free_cells=free, cell_size=float(maze.maze_size_scaling),
        walls=walls, _batch_factory=lambda n: pointmaze_batch(env_id, n, kwargs),
    )


def pointmaze_batch(env_id: str, num_envs: int, kwargs: dict[str, Any]):
    """The batch of PointMaze episodes the trainer steps: :class:`envs.maze_batch.PointMazeBatch` (one
    compiled model, the gymnasium env's trajectories bit for bit) for the adapter's task, else the
    serial batch of gymnasium envs."""
    from envs.maze_batch import BATCHED_KWARGS, PointMazeBatch

    if kwargs == BATCHED_KWARGS:
        return PointMazeBatch(env_id, num_envs, **kwargs)
    return SerialBatch([gym.make(env_id, **kwargs) for _ in range(num_envs)])


def _pointmaze_step_length(point_env) -> tuple[float, float]:
    """The farthest the PointMaze ball moves in one step, and the steps it needs from rest to get
    there: its velocity is clipped to ±5 per axis before the step, the largest push (action 1 through
    the motor gear) adds ``Δv = gear / mass · dt`` to it, and MuJoCo's semi-implicit Euler moves the
    ball by ``dt`` times the new velocity, so step ``i`` from rest moves at most
    ``√2 · dt · min(5 + Δv, i · Δv)`` (both axes at once give the √2; damping only slows it)."""
    m = point_env.model
    dt = m.opt.timestep * point_env.frame_skip
    mass = float(m.body_mass[1])
    dv = float(m.actuator_gear[:, 0].max()) / mass * dt
    vmax = 5.0 + dv
    return float(np.sqrt(2.0) * vmax * dt), vmax / dv


def _robot_adapter(env_id: str) -> StateGoalAdapter:
    """Fetch and AntMaze (:mod:`envs.robots`)."""
    from envs.robots import NO_TRUTH_IDS, goal_start, measured

    m = measured(env_id)
    goal_dim = len(m["goal_low"])
    fetch = env_id in FETCH_IDS
    return StateGoalAdapter(
        env_id=env_id, state_dim=len(m["rest"]), goal_dim=goal_dim, action_dim=len(m["action_low"]),
        velocity_dims=0, goal_low=m["goal_low"], goal_high=m["goal_high"], action_low=m["action_low"],
        action_high=m["action_high"], success_radius=m["distance_threshold"], inclusive=not fetch,
        max_episode_steps=m["max_episode_steps"], step_length=0.05 if fetch else 1.0,
        goal_start=goal_start(env_id), prepend_achieved=env_id in ANTMAZE_IDS, rest_state=m["rest"],
        state_center=m["state_center"], state_scale=m["state_scale"], has_truth=env_id not in NO_TRUTH_IDS,
    )


def make_adapter(env_id: str, env_kwargs: dict[str, Any] | None = None) -> StateGoalAdapter:
    """The adapter of ``env_id``; a clear error for an id it does not know. ``env_kwargs`` change the
    task of the coe-mj grids (:data:`GRID_TASK_KEYS`)."""
    if env_id in envs.ENV_IDS:
        return _grid_adapter(env_id, dict(env_kwargs or {}))
    if env_id in envs.DISCRETE_IDS:
        return _discrete_adapter(env_id, dict(env_kwargs or {}))
    if env_id in POINTMAZE_IDS or env_id in ROBOT_IDS:
        if env_kwargs:
            raise ConfigError(f"env_kwargs are not supported for {env_id}, got {env_kwargs}")
        return _pointmaze_adapter(env_id) if env_id in POINTMAZE_IDS else _robot_adapter(env_id)
    raise ConfigError(f"unknown env {env_id!r}; allowed: {', '.join(SUPPORTED_IDS)}")

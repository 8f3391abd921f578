"""Families whose state is not the goal: the Fetch arm (``FetchReach-v4``, ``FetchPush-v4``) and the ant
(``AntMaze_UMaze-v5``), seen through the same :class:`~envs.adapter.StateGoalAdapter` (issue "a robot
arm and a legged robot").

COE evaluates ``Q(m, π(m, g), g)`` at a *state* standing for the subgoal ``m`` (paper §5.2, and its own
limitation 1: there the state is the goal). Here ``goal_to_state`` has to choose one, and each choice
below is the state the robot is in *when it has just achieved ``m`` on its way to ``g``*, at rest:

* **FetchReach** (goal = gripper position): the gripper at ``m``, fingers as at reset (Reach blocks the
  gripper), every velocity 0. The observation is ``[grip_pos(3), gripper_state(2), grip_velp(3),
  gripper_vel(2)]``.
* **FetchPush** (goal = object position): the object at ``m`` on the table, unrotated, at rest, and the
  gripper **behind it**: 5 cm from the object's centre (the block's half-width 2.5 cm plus the finger's
  clearance) on the side away from ``g``, at the object's height, where a push towards ``g`` starts.
  Without a ``toward`` goal (a probe, a video frame) the gripper is 5 cm above the object. The
  observation is ``[grip_pos(3), object_pos(3), object_rel_pos(3) = object − grip, gripper_state(2),
  object_rot(3), object_velp(3), object_velr(3), grip_velp(3), gripper_vel(2)]``; the relative position
  is recomputed so the redundant entries agree.
* **AntMaze** (goal = torso ``x, y``): AntMaze's observation leaves the torso's ``x, y`` out (it is the
  achieved goal), so the adapter's state is ``[x, y, observation(105)]``. A subgoal's state is the ant at
  ``m`` in its reset pose: torso 0.75 up, upright, joints at 0, velocities and contact forces 0.

The adapter makes every one of them episodic, as the paper's tasks and PointMaze with
``continuing_task=False``: the episode terminates when the env's own ``info["is_success"]`` is 1 (Fetch
never terminates by itself; its success test is ``distance < 0.05``, strict). AntMaze is made with
``continuing_task=False`` (success ``distance <= 0.45``, as PointMaze).

Network inputs are scaled by a fixed centre and scale per state entry, measured once per process from
2,000 random-action steps (seed 0) and floored at 0.01 (HER's own code keeps running statistics; fixed
ones keep a run a function of its seed). Goal boxes for the Generator's tanh come from each env's goal
sampling (``initial gripper position ± target_range``; FetchPush's goals lie on the table, so their
``z`` range is a single value).

Ground truth (:meth:`~envs.adapter.StateGoalAdapter.true_steps`): FetchReach only — the gripper follows a
mocap target that moves at most 0.05 per axis per step (the action is scaled by 0.05), so ``d`` is the
fewest such steps that bring the gripper within 0.05 of the goal (:func:`envs.distances.cube_steps`), a
lower bound up to the weld's small overshoot. FetchPush has none (a pushed block slides on after the
push, so no speed bound holds for the object) and AntMaze has none (the ant's top speed has no closed
form); on them ``value_diagnostics`` and ``target_cap=speed`` are refused.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import gymnasium as gym
import numpy as np

FETCH_IDS = ("FetchReach-v4", "FetchPush-v4")
ANTMAZE_IDS = ("AntMaze_UMaze-v5",)
ROBOT_IDS = (*FETCH_IDS, *ANTMAZE_IDS)
#: no ground-truth distance (module docstring)
NO_TRUTH_IDS = ("FetchPush-v4", *ANTMAZE_IDS)
#: FetchPush: how far behind the object (away from the goal) a subgoal's gripper sits
PUSH_BEHIND = 0.05
FETCH_STEP = 0.05
SCALE_FLOOR = 0.01
SCALE_STEPS = 2_000


class TerminateOnSuccess(gym.Wrapper):
    """``terminated = info["is_success"]``: Fetch's goals become episodic, like the paper's tasks.
    ``info["success"]`` is set from Fetch's ``is_success`` (AntMaze reports ``success`` itself)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        success = bool(info.get("is_success", info.get("success", False)))
        info["success"] = success
        return obs, reward, terminated or success, truncated, info


def import_gymnasium_robotics():
    """``gymnasium_robotics``, registered with Gymnasium, without the notice it prints to stderr when
    imported (through ``farama_notifications``: AdroitHand reward functions changed in 1.2.1). A PointMaze
    or Fetch user would read that notice as being about their run, even on a one-line error."""
    try:
        import farama_notifications

        farama_notifications.notifications.pop("gymnasium_robotics", None)
    except ImportError:  # pragma: no cover - a dependency of gymnasium itself
        pass
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gymnasium_robotics


def _register() -> None:
    import_gymnasium_robotics()


def make_raw(env_id: str, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """The env as gymnasium-robotics makes it (AntMaze with ``continuing_task=False``), before the
    adapter's success termination."""
    _register()
    if env_id in ANTMAZE_IDS:
        kwargs = {"continuing_task": False, **kwargs}
    return gym.make(env_id, render_mode=render_mode, **kwargs)


def velocity_slices(env_id: str) -> list[slice]:
    """Where the adapter's state holds velocities (and, for the ant, contact forces): zero at rest."""
    if env_id == "FetchReach-v4":
        return [slice(5, 10)]
    if env_id == "FetchPush-v4":
        return [slice(14, 25)]
    return [slice(15, 107)]  # ant: [x, y, z, quat(4), joints(8), velocities(14), cfrc_ext(78)]


def goal_start(env_id: str) -> int:
    """Index of the goal inside the adapter's state."""
    return 3 if env_id == "FetchPush-v4" else 0


def adapter_state(env_id: str, obs: dict[str, np.ndarray]) -> np.ndarray:
    """The adapter's state of an observation (any leading dims)."""
    s = np.asarray(obs["observation"], dtype=np.float64)
    if env_id in ANTMAZE_IDS:
        return np.concatenate([np.asarray(obs["achieved_goal"], dtype=np.float64), s], axis=-1)
    return s


@cache
def measured(env_id: str) -> dict[str, Any]:
    """What the adapter needs from one env, measured once per process: the rest template (the reset
    state of seed 0, velocities zeroed), the goal box, the episode length, the action box, and the
    state scales from :data:`SCALE_STEPS` random steps."""
    env = make_raw(env_id)
    try:
        obs, _ = env.reset(seed=0)
        rest = adapter_state(env_id, obs).copy()
        for sl in velocity_slices(env_id):
            rest[sl] = 0.0
        u = env.unwrapped
        if env_id in FETCH_IDS:
            centre = np.asarray(u.initial_gripper_xpos[:3], dtype=np.float64)
            rng = float(u.target_range)
            low, high = centre - rng, centre + rng
            if not u.target_in_the_air:  # goals on the table
                low[2] = high[2] = float(u.height_offset)
        else:
            maze = u.maze
            free = np.array([maze.cell_rowcol_to_xy(np.array([i, j]))
                             for i in range(maze.map_length) for j in range(maze.map_width)
                             if maze.maze_map[i][j] != 1])
            half = maze.maze_size_scaling / 2
            low, high = free.min(axis=0) - half, free.max(axis=0) + half
        env.action_space.seed(0)
        states = []
        for _ in range(SCALE_STEPS):
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            states.append(adapter_state(env_id, obs))
            if term or trunc:
                obs, _ = env.reset()
        states = np.array(states)
        return {"rest": rest, "goal_low": low, "goal_high": high,
                "max_episode_steps": int(env.spec.max_episode_steps),
                "action_low": env.action_space.low.astype(np.float64),
                "action_high": env.action_space.high.astype(np.float64),
                "state_center": states.mean(axis=0),
                "state_scale": np.maximum(states.std(axis=0), SCALE_FLOOR),
                "distance_threshold": float(getattr(u, "distance_threshold", 0.45))}
    finally:
        env.close()


def _xp(x):
    """numpy or torch, whichever ``x`` is."""
    if isinstance(x, np.ndarray):
        return np
    import torch

    return torch


def _cat(parts: list, x) -> Any:
    return np.concatenate(parts, axis=-1) if _xp(x) is np else _xp(x).cat(parts, dim=-1)


def _template(rest: np.ndarray, goal) -> Any:
    """``rest`` broadcast to ``goal``'s leading dims, as ``goal``'s kind of array."""
    shape = (*goal.shape[:-1], len(rest))
    if _xp(goal) is np:
        return np.broadcast_to(rest.astype(goal.dtype), shape)
    import torch

    return torch.as_tensor(rest, dtype=goal.dtype, device=goal.device).expand(shape)


def robot_goal_to_state(env_id: str, rest: np.ndarray, goal, toward=None):
    """The state standing for subgoal ``goal`` (module docstring; numpy or torch, any leading dims);
    ``toward``: the goal being pursued (FetchPush places the gripper behind the object from it)."""
    base = _template(rest, goal)
    if env_id == "FetchReach-v4":
        return _cat([goal, base[..., 3:]], goal)
    if env_id in ANTMAZE_IDS:
        return _cat([goal, base[..., 2:]], goal)
    # FetchPush: gripper behind the object, object at the goal, relative position recomputed
    xp = _xp(goal)
    above = xp.zeros_like(goal)
    above[..., 2] = PUSH_BEHIND
    offset = above
    if toward is not None:
        d = toward[..., :2] - goal[..., :2]
        sq = (d * d).sum(-1, keepdims=True)
        behind = _cat([-PUSH_BEHIND * d / (sq + 1e-12) ** 0.5, 0.0 * goal[..., 2:]], goal)
        offset = xp.where(sq > 1e-12, behind, above)
    grip = goal + offset
    return _cat([grip, goal, goal - grip, base[..., 9:]], goal)

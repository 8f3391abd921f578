"""PointMaze episodes stepped as a batch: one compiled MuJoCo model, one ``MjData`` per slot, no wrappers.

``gymnasium-robotics``'s PointMaze builds its maze XML and compiles a MuJoCo model on every ``gym.make``
(0.2-0.4 s each here), and every step passes through four wrappers and the maze env's Python
(issue "every run cheaper": a run made 61 of them and spent ~18% of its time stepping them).
:class:`PointMazeBatch` makes the env once, takes its compiled model and maze, and steps ``n`` slots
with the calls the env itself makes, in the same order, so a slot's trajectory is the gymnasium env's
for the same seed and actions, bit for bit (``tests/test_maze_batch.py`` checks observations, rewards,
terminations, truncations and successes against :class:`~envs.adapter.SerialBatch` of real envs):

* ``reset(seed)``: slot ``i`` seeds its own generator as ``gym.Env.reset(seed=seed + i)`` does, draws
  the goal cell and its ±¼-cell noise, then the start cell (redrawn while within half a cell of the
  goal) and its noise (``MazeEnv.reset``), then ``mj_resetData`` and the state ``(start, 0)`` with
  ``mj_forward`` (``MujocoEnv.reset``, ``PointEnv.reset_model``); a later reset of the slot (after its
  episode ends) goes on with the slot's generator, as an unseeded ``env.reset()`` does;
* ``step(actions)``: the action clipped to ``[-1, 1]``, the velocity clipped to ``±5`` and set back
  with ``mj_forward``, ``ctrl = action``, one ``mj_step`` (``PointEnv.step``); success and termination
  are ``‖achieved − goal‖ ≤ 0.45`` (``continuing_task=False``), the sparse reward is success as a
  float, and the time limit truncates at the registration's ``max_episode_steps`` (``TimeLimit``).

Only the task the adapter makes (``continuing_task=False``, the default sparse reward and maze) is
batched; other kwargs fall back to the serial batch of gymnasium envs. ``mj_rnePostConstraint``, which
the env calls after each step, is left out: it fills force fields that no observation reads.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: the kwargs of the task this batch reproduces (the adapter's PointMaze task)
BATCHED_KWARGS = {"continuing_task": False}
SUCCESS = 0.45
VELOCITY_LIMIT = 5.0


class PointMazeBatch:
    """``n`` PointMaze episodes behind the batch interface of :class:`~envs.adapter.SerialBatch`."""

    def __init__(self, env_id: str, num_envs: int, **kwargs: Any):
        import mujoco

        if kwargs != BATCHED_KWARGS:
            raise ValueError(f"PointMazeBatch reproduces {BATCHED_KWARGS} only, got {kwargs}")
        self._mj = mujoco
        env = gym.make(env_id, **kwargs)
        u = env.unwrapped
        self._env = env  # kept: it owns the model
        self.model = u.point_env.model
        self.maze = u.maze
        self.goal_cells = [np.asarray(c, dtype=np.float64) for c in self.maze.unique_goal_locations]
        self.reset_cells = [np.asarray(c, dtype=np.float64) for c in self.maze.unique_reset_locations]
        self.noise = float(u.position_noise_range)
        self.scaling = float(self.maze.maze_size_scaling)
        self.max_episode_steps = int(env.spec.max_episode_steps)
        self.init_qpos = u.point_env.init_qpos.copy()
        self.init_qvel = u.point_env.init_qvel.copy()
        self.num_envs = int(num_envs)
        self.data = [mujoco.MjData(self.model) for _ in range(self.num_envs)]
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(self.num_envs)]
        self.goals = np.zeros((self.num_envs, 2))
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._obs = np.zeros((self.num_envs, 4))

    # ---- MazeEnv.reset, PointMazeEnv.reset, MujocoEnv.reset ------------------------------------------
    def _noisy(self, rng: np.random.Generator, xy: np.ndarray) -> np.ndarray:
        xy = xy.copy()
        xy[0] += rng.uniform(low=-self.noise, high=self.noise) * self.scaling
        xy[1] += rng.uniform(low=-self.noise, high=self.noise) * self.scaling
        return xy

    def _reset_slot(self, i: int) -> None:
        rng = self.rngs[i]
        goal = self._noisy(rng, self.goal_cells[int(rng.integers(low=0, high=len(self.goal_cells)))])
        start = goal.copy()
        while np.linalg.norm(start - goal) <= 0.5 * self.scaling:
            start = self.reset_cells[int(rng.integers(low=0, high=len(self.reset_cells)))].copy()
        start = self._noisy(rng, start)
        d = self.data[i]
        self._mj.mj_resetData(self.model, d)
        qpos = self.init_qpos.copy()
        qpos[:2] = start
        d.qpos[:] = qpos
        d.qvel[:] = self.init_qvel
        self._mj.mj_forward(self.model, d)
        self.goals[i] = goal
        self.elapsed[i] = 0
        self._obs[i, :2], self._obs[i, 2:] = d.qpos, d.qvel

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        from gymnasium.utils import seeding

        for i in range(self.num_envs):
            if seed is not None:
                self.rngs[i] = seeding.np_random(seed + i)[0]
            self._reset_slot(i)
        return self._observation(self._obs)

    def place(self, starts: np.ndarray, goals: np.ndarray) -> dict[str, np.ndarray]:
        """Put slot ``i``'s ball at rest at ``starts[i]`` with goal ``goals[i]`` (after :meth:`reset`,
        for its first episode: a fixed start-goal set of :mod:`envs.pair_sets`); later resets of a slot
        draw from its generator as always."""
        for i, d in enumerate(self.data):
            self._mj.mj_resetData(self.model, d)
            qpos = self.init_qpos.copy()
            qpos[:2] = starts[i]
            d.qpos[:] = qpos
            d.qvel[:] = self.init_qvel
            self._mj.mj_forward(self.model, d)
            self.goals[i] = goals[i]
            self.elapsed[i] = 0
            self._obs[i, :2], self._obs[i, 2:] = d.qpos, d.qvel
        return self._observation(self._obs)

    def _observation(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {"observation": obs.copy(), "achieved_goal": obs[:, :2].copy(),
                "desired_goal": self.goals.copy()}

    # ---- PointEnv.step, MazeEnv's reward and termination, TimeLimit ----------------------------------
    def step(self, actions: np.ndarray):
        mj, model = self._mj, self.model
        actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        final = np.empty_like(self._obs)
        for i, d in enumerate(self.data):
            # PointEnv._clip_velocity sets the clipped velocity with mj_forward; mj_step computes the
            # same forward pass itself (and mj_forward leaves the solver's warm start alone), so the
            # extra pass changes nothing and is left out (tested bit for bit)
            np.clip(d.qvel, -VELOCITY_LIMIT, VELOCITY_LIMIT, out=d.qvel)
            d.ctrl[:] = actions[i]
            mj.mj_step(model, d)
            final[i, :2], final[i, 2:] = d.qpos, d.qvel
        goals = self.goals.copy()
        success = np.linalg.norm(final[:, :2] - goals, axis=-1) <= SUCCESS
        self.elapsed += 1
        truncated = self.elapsed >= self.max_episode_steps
        final_obs = {"observation": final, "achieved_goal": final[:, :2].copy(), "desired_goal": goals}
        self._obs = final.copy()
        for i in np.flatnonzero(success | truncated):
            self._reset_slot(int(i))
        info = {"success": success.copy(), "final_observation": final_obs}
        return self._observation(self._obs), success.astype(np.float64), success, truncated, info

    def close(self) -> None:
        self._env.close()

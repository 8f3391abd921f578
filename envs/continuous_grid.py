"""The continuous gridworld of paper §6.2, in numpy: ``coe_mj/ContinuousGrid-v0`` and a batched form.

One step: ``position ← clip(position + clip(action, −1, 1) + ε, −20, 20)`` with
``ε ~ N(0, 0.1²·I)``; success, and termination, when ``‖position − goal‖ < 0.5``; truncation after 50
steps (``max_episode_steps`` of the registration). The observation is the GoalEnv dict with the
position as ``observation`` and ``achieved_goal``.

Random streams: each episode stream (one env, or one slot of the batch) has a *task* generator (starts
and goals) and a *noise* generator (action noise, drawn ``NOISE_CHUNK`` steps at a time). Both come
from the seed in the same way for :class:`ContinuousGridEnv` and :class:`ContinuousGridBatch`, so slot
``i`` of a batch seeded ``s`` makes the same transitions as a single env seeded ``s + i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from envs.drawing import TopDownCanvas, draw_task
from envs.goal_task import (
    NOISE_CHUNK,
    GoalTaskEnv,
    GoalTaskSpec,
    Streams,
    batch_streams,
    sample_task,
    sparse_reward,
)


def grid_step(position: np.ndarray, action: np.ndarray, noise: np.ndarray, spec: GoalTaskSpec) -> np.ndarray:
    """The transition of paper §6.2, for one position or a batch (…, 2)."""
    m, h = spec.max_action, spec.half_size
    return np.clip(position + np.clip(action, -m, m) + noise, -h, h)


def goal_spaces(low: np.ndarray, high: np.ndarray, goal_low: np.ndarray,
                goal_high: np.ndarray) -> spaces.Dict:
    return spaces.Dict({
        "observation": spaces.Box(low, high, dtype=np.float64),
        "achieved_goal": spaces.Box(goal_low, goal_high, dtype=np.float64),
        "desired_goal": spaces.Box(goal_low, goal_high, dtype=np.float64),
    })


class ContinuousGridEnv(GoalTaskEnv):
    """``coe_mj/ContinuousGrid-v0``: a point in ``[-20, 20]²`` moved by noisy actions (paper §6.2).

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (a top-down picture: agent, goal, trail, subgoal).
        noise_std, goal_radius, half_size, max_action: the task numbers (:class:`GoalTaskSpec`).
        render_size: side of the rendered picture in pixels.

    ``reset(options={"start": (x, y), "goal": (x, y)})`` places either or both.
    :meth:`set_subgoal` sets a point drawn as the agent's current subgoal.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, noise_std: float = 0.1, goal_radius: float = 0.5,
                 half_size: float = 20.0, max_action: float = 1.0, render_size: int = 400):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.spec_task = GoalTaskSpec(half_size=half_size, max_action=max_action, noise_std=noise_std,
                                      goal_radius=goal_radius)
        self.render_mode = render_mode
        h = np.full(2, half_size)
        self.observation_space = goal_spaces(-h, h, -h, h)
        self.action_space = spaces.Box(-max_action, max_action, shape=(2,), dtype=np.float32)
        self._streams: Streams | None = None
        self.position = np.zeros(2)
        self.goal = np.zeros(2)
        self.subgoal: np.ndarray | None = None
        self._trail: list[np.ndarray] = []
        self._canvas = TopDownCanvas(render_size, half_size) if render_mode else None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.position, self.goal = self.reset_task(seed, options)
        self.subgoal = None
        if self.render_mode:
            self._trail = [self.position.copy()]
        return self._obs(), {"success": self._success(), "is_success": self._success()}

    def step(self, action):
        self.position = grid_step(self.position, np.asarray(action, dtype=np.float64),
                                  self._streams.noise(), self.spec_task)
        if self.render_mode:
            self._trail.append(self.position.copy())
        obs = self._obs()
        success = self._success()
        info = {"success": success, "is_success": success}
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        terminated = self.compute_terminated(obs["achieved_goal"], obs["desired_goal"], info)
        return obs, reward, terminated, False, info

    def set_subgoal(self, subgoal) -> None:
        """Draw ``subgoal`` (an (x, y) point, or None) in the next rendered frames."""
        self.subgoal = None if subgoal is None else np.asarray(subgoal, dtype=np.float64).reshape(2)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return draw_task(self._canvas, self.position, self.goal, self.spec_task.goal_radius,
                         trail=self._trail, subgoal=self.subgoal)

    def _success(self) -> bool:
        return bool(sparse_reward(self.position, self.goal, self.spec_task.goal_radius))

    def _obs(self) -> dict[str, np.ndarray]:
        p = self.position.copy()
        return {"observation": p, "achieved_goal": p.copy(), "desired_goal": self.goal.copy()}


class ContinuousGridBatch:
    """``num_envs`` continuous-gridworld episodes stepped as arrays, with the transitions of
    :class:`ContinuousGridEnv` (slot ``i`` of a batch seeded ``s`` ≡ a single env seeded ``s + i``).

    :meth:`step` resets finished slots at once (gymnasium's same-step autoreset): the returned
    observation is the new episode's first one, and ``info["final_observation"]`` holds every slot's
    true next observation. ``info["success"]``, ``terminated`` and ``truncated`` refer to that step.
    """

    def __init__(self, num_envs: int, spec: GoalTaskSpec | None = None):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = int(num_envs)
        self.spec = spec or GoalTaskSpec()
        self.position = np.zeros((self.num_envs, 2))
        self.goal = np.zeros((self.num_envs, 2))
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._streams: list[Streams] = []
        self._noise = np.empty((self.num_envs, NOISE_CHUNK, 2))
        self._k = NOISE_CHUNK

    def reset(self, seed: int | Sequence[int] | None = None) -> dict[str, np.ndarray]:
        self._streams = batch_streams(seed, self.num_envs, self.spec.noise_std)
        self._k = NOISE_CHUNK
        for i in range(self.num_envs):
            self._new_episode(i)
        return self.observation()

    def _new_episode(self, i: int) -> None:
        self.position[i], self.goal[i] = sample_task(self._streams[i].task, self.spec)
        self.elapsed[i] = 0

    def _next_noise(self) -> np.ndarray:
        if self._k >= NOISE_CHUNK:
            for i, st in enumerate(self._streams):
                self._noise[i] = st.noise_chunk()
            self._k = 0
        self._k += 1
        return self._noise[:, self._k - 1]

    def observation(self) -> dict[str, np.ndarray]:
        p = self.position.copy()
        return {"observation": p, "achieved_goal": p.copy(), "desired_goal": self.goal.copy()}

    def step(self, actions: np.ndarray):
        if not self._streams:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2)
        self.position = grid_step(self.position, actions, self._next_noise(), self.spec)
        self.elapsed += 1
        final = self.observation()
        reward = sparse_reward(self.position, self.goal, self.spec.goal_radius)
        terminated = reward > 0
        truncated = (self.elapsed >= self.spec.max_episode_steps) & ~terminated
        for i in np.flatnonzero(terminated | truncated):
            self._new_episode(int(i))
        info = {"success": terminated.copy(), "final_observation": final}
        return self.observation(), reward, terminated, truncated, info

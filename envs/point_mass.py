"""``coe_mj/PointMassGrid-v0``: the continuous gridworld task as MuJoCo physics.

A ball (radius 0.25, mass 1) on two slide joints in a 40×40 arena walled on four sides. Each axis
has a velocity actuator (``kv = 50``: the velocity follows its target with a 0.02 s time constant,
integrated implicitly); the target velocity is ``SPEED · (clip(action, −1, 1) + ε)`` with
``ε ~ N(0, 0.1²)`` added *before* it is applied, ``SPEED = 1 / (frame_skip · timestep) = 10`` units/s.
With ``timestep = 0.02`` s and ``frame_skip = 5`` an env step is 0.1 s, so a held action of magnitude
1 moves the ball one unit per step; from rest the first step covers 0.8 (inertia), and reversing takes
a step to turn. The ball collides with the walls: MuJoCo softens contacts to a time constant of two
timesteps, so the walls carry a 0.1 contact margin; a ball pushed into a wall rests 0.1 short of it
(centre at ±19.9, still within the goal radius of any goal) and a hard push overshoots by up to ~0.2
for a moment, so position spaces allow ±20.5. Sliding along a wall costs speed (friction). The floor
carries no contact. Ten 0.01 s substeps would stop the ball at the wall exactly but cost twice the
time per step; this choice keeps a step as cheap as PointMaze's (see ``scripts/bench_envs.py``).

Observation ``[x, y, vx, vy]`` (the physics state) while goals are ``[x, y]``, as in PointMaze.
Start and goal are uniform over ``[-20, 20]²``; success, and termination, at distance < 0.5; 50 steps.
The scene has a goal disc (its radius is the success radius) and a subgoal marker placed with
:meth:`PointMassGridEnv.set_subgoal`; both are mocap bodies without contacts.
"""

from __future__ import annotations

import os
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from envs.continuous_grid import goal_spaces  # noqa: E402
from envs.goal_task import (  # noqa: E402
    GoalTaskEnv,
    GoalTaskSpec,
    Streams,
    batch_streams,
    sample_task,
    sparse_reward,
)

TIMESTEP = 0.02
FRAME_SKIP = 5
WALL_MARGIN = 0.1
SPEED = 1.0 / (TIMESTEP * FRAME_SKIP)
BALL_RADIUS = 0.25
HIDDEN = np.array([0.0, 0.0, -10.0])
#: Velocity bound of the observation space: 5x the top speed (reaching it would take 40-sigma noise).
VELOCITY_BOUND = 5 * SPEED


def arena_xml(half: float = 20.0, goal_radius: float = 0.5) -> str:
    """The MJCF of the arena: inner wall faces at ±(half + ball radius), so the centre stays in ±half."""
    inner = half + BALL_RADIUS
    t = 0.25  # wall half-thickness
    walls = "\n".join(
        f'    <geom name="wall_{n}" type="box" pos="{x} {y} 0.5" size="{sx} {sy} 0.5" material="wall"'
        f' margin="{WALL_MARGIN}"/>'
        for n, x, y, sx, sy in [
            ("east", inner + t, 0, t, inner + 2 * t), ("west", -inner - t, 0, t, inner + 2 * t),
            ("north", 0, inner + t, inner + 2 * t, t), ("south", 0, -inner - t, inner + 2 * t, t),
        ]
    )
    cam_z = (inner + 2 * t) / np.tan(np.radians(19.0)) + 1.0
    return f"""<mujoco model="point_mass_grid">
  <option timestep="{TIMESTEP}" integrator="implicitfast"/>
  <visual><global offwidth="1024" offheight="1024"/><quality shadowsize="0"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".93 .93 .90" rgb2=".86 .86 .83"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="wall" rgba=".35 .35 .38 1"/>
  </asset>
  <default><geom contype="1" conaffinity="1" friction="0.5 0.005 0.0001"/></default>
  <worldbody>
    <light pos="0 0 60" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="{inner + 2 * t} {inner + 2 * t} 0.1" material="grid"
          contype="0" conaffinity="0"/>
{walls}
    <body name="ball" pos="0 0 {BALL_RADIUS}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="ball" type="sphere" size="{BALL_RADIUS}" mass="1" rgba=".16 .35 .78 1"/>
    </body>
    <body name="goal" mocap="true" pos="0 0 0.01">
      <geom type="cylinder" size="{goal_radius} 0.01" rgba=".16 .67 .24 .6" contype="0" conaffinity="0"/>
    </body>
    <body name="subgoal" mocap="true" pos="{HIDDEN[0]} {HIDDEN[1]} {HIDDEN[2]}">
      <geom type="sphere" size="0.3" rgba=".94 .55 .08 .9" contype="0" conaffinity="0"/>
    </body>
    <camera name="top" pos="0 0 {cam_z:.3f}" xyaxes="1 0 0 0 1 0" fovy="38"/>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="50" ctrllimited="false"/>
    <velocity name="vy" joint="y" kv="50" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


def position_bounds(half: float) -> np.ndarray:
    return np.full(2, half + 0.5)


class PointMassGridEnv(GoalTaskEnv):
    """The MuJoCo point-mass gridworld (see the module docstring for the physics).

    Args:
        render_mode: ``None`` or ``"rgb_array"`` (offscreen, from the top camera).
        noise_std, goal_radius, half_size: the task numbers (:class:`envs.goal_task.GoalTaskSpec`).
        width, height: rendered picture size in pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, noise_std: float = 0.1, goal_radius: float = 0.5,
                 half_size: float = 20.0, width: int = 480, height: int = 480):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.spec_task = GoalTaskSpec(noise_std=noise_std, goal_radius=goal_radius, half_size=half_size)
        self.render_mode = render_mode
        self.model = mujoco.MjModel.from_xml_string(arena_xml(self.spec_task.half_size, goal_radius))
        self.data = mujoco.MjData(self.model)
        self._goal_mocap = self.model.body("goal").mocapid[0]
        self._subgoal_mocap = self.model.body("subgoal").mocapid[0]
        p = position_bounds(self.spec_task.half_size)
        vmax = np.full(2, VELOCITY_BOUND)
        h = np.full(2, self.spec_task.half_size)
        self.observation_space = goal_spaces(np.concatenate([-p, -vmax]), np.concatenate([p, vmax]), -p, p)
        self.observation_space["desired_goal"] = spaces.Box(-h, h, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.goal = np.zeros(2)
        self.subgoal: np.ndarray | None = None
        self._streams: Streams | None = None
        self._ctrl = np.zeros(2)
        self._radius2 = goal_radius**2
        self._width, self._height = width, height
        self._renderer: mujoco.Renderer | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        start, self.goal = self.reset_task(seed, options)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:2] = start
        self.data.mocap_pos[self._goal_mocap, :2] = self.goal
        self.set_subgoal(None)
        obs = self._obs()
        success = self._success(obs)
        return obs, {"success": success, "is_success": success}

    def step(self, action):
        a = np.minimum(np.maximum(np.asarray(action, dtype=np.float64), -1.0), 1.0)
        np.multiply(a + self._streams.noise(), SPEED, out=self._ctrl)
        self.data.ctrl[:] = self._ctrl
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
        obs = self._obs()
        success = self._success(obs)
        return obs, float(success), success, False, {"success": success, "is_success": success}

    def set_subgoal(self, subgoal) -> None:
        """Place the subgoal marker at ``subgoal`` (x, y), or hide it with None."""
        if subgoal is None:
            self.subgoal = None
            self.data.mocap_pos[self._subgoal_mocap] = HIDDEN
        else:
            self.subgoal = np.asarray(subgoal, dtype=np.float64).reshape(2)
            self.data.mocap_pos[self._subgoal_mocap] = [*self.subgoal, 0.3]

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self._height, self._width)
        mujoco.mj_forward(self.model, self.data)  # kinematics for the picture only
        self._renderer.update_scene(self.data, camera="top")
        return self._renderer.render().copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _success(self, obs) -> bool:
        """Distance to the goal below the radius (squared, on scalars: this is on the step's hot path)."""
        dx, dy = obs["achieved_goal"] - self.goal
        return bool(dx * dx + dy * dy < self._radius2)

    def _obs(self) -> dict[str, np.ndarray]:
        pos = self.data.qpos[:2].copy()
        return {"observation": np.concatenate([pos, self.data.qvel[:2]]), "achieved_goal": pos,
                "desired_goal": self.goal.copy()}


class PointMassGridBatch:
    """Many point-mass episodes stepped together through ``mujoco.rollout`` (a C loop over the batch
    with a thread pool), with the transitions of :class:`PointMassGridEnv` seeded ``s + i`` in slot
    ``i``. Same-step autoreset as :class:`envs.continuous_grid.ContinuousGridBatch`."""

    def __init__(self, num_envs: int, spec: GoalTaskSpec | None = None, nthread: int | None = None):
        from mujoco import rollout

        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = int(num_envs)
        self.spec = spec or GoalTaskSpec()
        self.model = mujoco.MjModel.from_xml_string(arena_xml(self.spec.half_size, self.spec.goal_radius))
        nthread = min(os.cpu_count() or 1, 4) if nthread is None else nthread
        self._datas = [mujoco.MjData(self.model) for _ in range(max(nthread, 1))]
        self._rollout = rollout.Rollout(nthread=nthread)
        self._spec_state = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        data = mujoco.MjData(self.model)
        self._reset_state = np.empty(mujoco.mj_stateSize(self.model, self._spec_state))
        mujoco.mj_getState(self.model, data, self._reset_state, self._spec_state)
        self._qpos = 1  # FULLPHYSICS layout: time, qpos, qvel, act, ...
        self._qvel = 1 + self.model.nq
        self.state = np.tile(self._reset_state, (self.num_envs, 1))
        self.goal = np.zeros((self.num_envs, 2))
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._streams: list[Streams] = []
        self._control = np.zeros((self.num_envs, FRAME_SKIP, self.model.nu))
        # preallocated rollout arguments (skip_checks=True wants one model per batch row)
        self._models = [self.model] * self.num_envs
        self._states = np.empty((self.num_envs, FRAME_SKIP, len(self._reset_state)))
        self._sensors = np.empty((self.num_envs, FRAME_SKIP, 0))

    def reset(self, seed: int | list[int] | None = None) -> dict[str, np.ndarray]:
        self._streams = batch_streams(seed, self.num_envs, self.spec.noise_std)
        for i in range(self.num_envs):
            self._new_episode(i)
        return self.observation()

    def _new_episode(self, i: int) -> None:
        start, self.goal[i] = sample_task(self._streams[i].task, self.spec)
        self.state[i] = self._reset_state
        self.state[i, self._qpos:self._qpos + 2] = start
        self.elapsed[i] = 0

    def observation(self) -> dict[str, np.ndarray]:
        pos = self.state[:, self._qpos:self._qpos + 2].copy()
        vel = self.state[:, self._qvel:self._qvel + 2]
        return {"observation": np.concatenate([pos, vel], axis=1), "achieved_goal": pos,
                "desired_goal": self.goal.copy()}

    def step(self, actions: np.ndarray):
        if not self._streams:
            raise RuntimeError("call reset() before step()")
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2), -1.0, 1.0)
        noise = np.stack([st.noise() for st in self._streams])
        self._control[:] = ((a + noise) * SPEED)[:, None, :]
        self._rollout.rollout(self._models, self._datas, self.state, self._control, nstep=FRAME_SKIP,
                              skip_checks=True, state=self._states, sensordata=self._sensors)
        self.state = self._states[:, -1].copy()
        self.elapsed += 1
        final = self.observation()
        reward = sparse_reward(final["achieved_goal"], self.goal, self.spec.goal_radius)
        terminated = reward > 0
        truncated = (self.elapsed >= self.spec.max_episode_steps) & ~terminated
        for i in np.flatnonzero(terminated | truncated):
            self._new_episode(int(i))
        info = {"success": terminated.copy(), "final_observation": final}
        return self.observation(), reward, terminated, truncated, info

    def close(self) -> None:
        self._rollout.close()

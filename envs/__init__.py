"""coe-mj goal-reaching environments. Importing this package registers them with Gymnasium:

* ``coe_mj/ContinuousGrid-v0`` — the paper's continuous gridworld (§6.2) in numpy;
* ``coe_mj/PointMassGrid-v0`` — the same task as a MuJoCo point mass with inertia and walls;
* ``coe_mj/ContinuousGridDiscrete-v0``, ``coe_mj/PointMassGridDiscrete-v0`` — both with nine discrete
  moves (:mod:`envs.discrete`), for DQN and COE-DQN.

:mod:`envs.adapter` gives agents one view of these and of gymnasium-robotics PointMaze.
Offscreen rendering uses ``MUJOCO_GL=egl`` unless the variable is already set.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register, registry  # noqa: E402

from envs.goal_task import GoalTaskSpec  # noqa: E402

MAX_EPISODE_STEPS = GoalTaskSpec().max_episode_steps

ENV_IDS = ("coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0")
DISCRETE_IDS = ("coe_mj/ContinuousGridDiscrete-v0", "coe_mj/PointMassGridDiscrete-v0")


def register_envs() -> None:
    """Register the coe-mj envs (a no-op when they already are)."""
    entries = {
        "coe_mj/ContinuousGrid-v0": "envs.continuous_grid:ContinuousGridEnv",
        "coe_mj/PointMassGrid-v0": "envs.point_mass:PointMassGridEnv",
        "coe_mj/ContinuousGridDiscrete-v0": "envs.discrete:make_continuous_grid_discrete",
        "coe_mj/PointMassGridDiscrete-v0": "envs.discrete:make_point_mass_grid_discrete",
    }
    for env_id, entry in entries.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry, max_episode_steps=MAX_EPISODE_STEPS)


register_envs()

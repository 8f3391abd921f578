"""Discrete-action variants of the gridworlds (paper appendix A, Algorithm 2: COE-DQN).

Nine actions: the eight moves with components in {−1, 0, 1} and "stay", applied to the continuous
task unchanged (same noise σ = 0.1 added to the move, goal radius 0.5, bounds, 50-step episodes).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

#: Action i moves by MOVES[i]: the eight neighbours, then stay (index 8).
MOVES = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if (dx, dy) != (0, 0)] + [(0, 0)],
                 dtype=np.float64)


class DiscreteMoves(gym.ActionWrapper):
    """``Discrete(9)`` actions for a goal env with a 2-D continuous action box."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.action_space = spaces.Discrete(len(MOVES))

    def action(self, action) -> np.ndarray:
        return MOVES[int(np.asarray(action).reshape(-1)[0])].astype(np.float32)

    def set_subgoal(self, subgoal) -> None:
        self.env.unwrapped.set_subgoal(subgoal)


class DiscreteBatch:
    """A continuous batch driven by action indices (n,) through :data:`MOVES`."""

    def __init__(self, batch):
        self.batch = batch
        self.num_envs = batch.num_envs

    def reset(self, seed=None):
        return self.batch.reset(seed=seed)

    def step(self, actions):
        return self.batch.step(MOVES[np.asarray(actions, dtype=np.int64).reshape(-1)])


def make_continuous_grid_discrete(**kwargs) -> gym.Env:
    from envs.continuous_grid import ContinuousGridEnv

    return DiscreteMoves(ContinuousGridEnv(**kwargs))


def make_point_mass_grid_discrete(**kwargs) -> gym.Env:
    from envs.point_mass import PointMassGridEnv

    return DiscreteMoves(PointMassGridEnv(**kwargs))

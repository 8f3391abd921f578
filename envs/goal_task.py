"""What every coe-mj goal-reaching task shares: the square, the noise, the goal radius, the sparse
reward, and the task sampler (paper §6.2).

The continuous gridworld of the paper: positions in ``[-20, 20]²``, actions in ``[-1, 1]²``, Gaussian
action noise with standard deviation 0.1, success when ``‖position − goal‖ < 0.5``, 50-step episodes,
start and goal uniform over the square. Both ``coe_mj/ContinuousGrid-v0`` (numpy) and
``coe_mj/PointMassGrid-v0`` (MuJoCo) take their numbers from :class:`GoalTaskSpec`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from coe_base.errors import ConfigError

NOISE_CHUNK = 64


@dataclass(frozen=True)
class GoalTaskSpec:
    """Numbers of the goal-reaching task.

    Attributes:
        half_size: positions and goals lie in ``[-half_size, half_size]²`` (paper: 20).
        max_action: actions are clipped to ``[-max_action, max_action]²`` (paper: 1).
        noise_std: standard deviation of the Gaussian noise added to each action component (paper: 0.1).
        goal_radius: success when the distance to the goal is below this (paper: 0.5).
        max_episode_steps: episodes are truncated after this many steps (paper: 50).
    """

    half_size: float = 20.0
    max_action: float = 1.0
    noise_std: float = 0.1
    goal_radius: float = 0.5
    max_episode_steps: int = 50

    def __post_init__(self) -> None:
        for name in ("half_size", "max_action", "goal_radius"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.noise_std >= 0:
            raise ConfigError(f"noise_std must be >= 0, got {self.noise_std}")
        if int(self.max_episode_steps) < 1:
            raise ConfigError(f"max_episode_steps must be >= 1, got {self.max_episode_steps}")


def goal_distance(achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(achieved, dtype=np.float64) - np.asarray(desired, dtype=np.float64),
                          axis=-1)


def sparse_reward(achieved: np.ndarray, desired: np.ndarray, radius: float) -> np.ndarray:
    """1.0 where the achieved goal is within ``radius`` of the desired goal, else 0.0 (vectorised)."""
    return (goal_distance(achieved, desired) < radius).astype(np.float64)


def sample_task(rng: np.random.Generator, spec: GoalTaskSpec) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal uniform over the square; drawn again while the start already succeeds."""
    h = spec.half_size
    while True:
        start = rng.uniform(-h, h, size=2)
        goal = rng.uniform(-h, h, size=2)
        if goal_distance(start, goal) >= spec.goal_radius:
            return start, goal


def point_from_options(options: dict[str, Any] | None, key: str, spec: GoalTaskSpec) -> np.ndarray | None:
    """``options[key]`` as a point of the square, or None; a clear error for anything else."""
    if not options or options.get(key) is None:
        return None
    try:
        p = np.asarray(options[key], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"reset option {key!r} must be an (x, y) pair, got {options[key]!r}") from None
    h = spec.half_size
    if p.shape != (2,) or not np.all(np.isfinite(p)) or np.any(np.abs(p) > h):
        raise ConfigError(f"reset option {key!r} must be an (x, y) pair inside [-{h:g}, {h:g}]², "
                          f"got {options[key]!r}")
    return p


def unknown_options(options: dict[str, Any] | None, allowed: tuple[str, ...] = ("start", "goal")) -> None:
    extra = sorted(set(options or {}) - set(allowed))
    if extra:
        raise ConfigError(f"unknown reset option(s) {extra}; allowed: {', '.join(allowed)}")


class Streams:
    """The task and noise generators of one episode stream, made from a seeded generator.

    Noise is drawn ``NOISE_CHUNK`` steps at a time; a batch draws its slots' chunks from the same
    generators, so slot ``i`` of a batch seeded ``s`` matches a single env seeded ``s + i``.
    """

    def __init__(self, rng: np.random.Generator, noise_std: float):
        self.task = rng
        self.noise_rng = np.random.default_rng(rng.integers(2**63))
        self.noise_std = noise_std
        self._chunk = np.empty((0, 2))
        self._i = 0

    def noise(self) -> np.ndarray:
        if self._i >= len(self._chunk):
            self._chunk = self.noise_chunk()
            self._i = 0
        self._i += 1
        return self._chunk[self._i - 1]

    def noise_chunk(self) -> np.ndarray:
        return self.noise_rng.normal(0.0, self.noise_std, size=(NOISE_CHUNK, 2))


def batch_streams(seed: int | Sequence[int] | None, num_envs: int, noise_std: float) -> list[Streams]:
    """One :class:`Streams` per slot: slot ``i`` seeded ``seed + i`` (or ``seed[i]``), as
    ``gymnasium.Env.reset(seed=...)`` seeds a single env."""
    seeds = (list(seed) if isinstance(seed, Sequence) else
             [None if seed is None else seed + i for i in range(num_envs)])
    if len(seeds) != num_envs:
        raise ValueError(f"got {len(seeds)} seeds for {num_envs} envs")
    return [Streams(seeding.np_random(s)[0], noise_std) for s in seeds]


class GoalTaskEnv(gym.Env):
    """What both coe-mj goal envs share: the sparse reward, termination on success, the task reset.

    It has the interface of gymnasium-robotics' ``GoalEnv`` (the dict observation ``observation`` /
    ``achieved_goal`` / ``desired_goal``, vectorised ``compute_reward``, ``compute_terminated``,
    ``compute_truncated``) without importing gymnasium-robotics, whose import prints a notice about
    its Adroit envs; PointMaze imports it where it is used.
    """

    spec_task: GoalTaskSpec
    _streams: Streams | None = None

    def reset_task(self, seed: int | None, options: dict[str, Any] | None) -> tuple[np.ndarray, np.ndarray]:
        """Seed (when asked) and return the episode's start and goal: from ``options`` where given,
        otherwise drawn by :func:`sample_task`."""
        gym.Env.reset(self, seed=seed)
        if seed is not None or self._streams is None:
            self._streams = Streams(self.np_random, self.spec_task.noise_std)
        unknown_options(options)
        start = point_from_options(options, "start", self.spec_task)
        goal = point_from_options(options, "goal", self.spec_task)
        if start is None or goal is None:
            s, g = sample_task(self._streams.task, self.spec_task)
            start = s if start is None else start
            goal = g if goal is None else goal
        return start.copy(), goal.copy()

    def compute_reward(self, achieved_goal, desired_goal, info):
        """Sparse 0/1 reward, vectorised over leading dimensions (as PointMaze's)."""
        return sparse_reward(achieved_goal, desired_goal, self.spec_task.goal_radius)

    def compute_terminated(self, achieved_goal, desired_goal, info):
        return bool(self.compute_reward(achieved_goal, desired_goal, info))

    def compute_truncated(self, achieved_goal, desired_goal, info):
        return False  # the TimeLimit wrapper of the registration truncates

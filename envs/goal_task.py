"""What every coe-mj goal-reaching task shares: the square, the noise, the goal radius, the sparse
reward, and the task sampler (paper §6.2).

The continuous gridworld of the paper: positions in ``[-20, 20]²``, actions in ``[-1, 1]²``, Gaussian
action noise with standard deviation 0.1, success when ``‖position − goal‖ < 0.5``, 50-step episodes,
start and goal uniform over the square. Both ``coe_mj/ContinuousGrid-v0`` (numpy) and
``coe_mj/PointMassGrid-v0`` (MuJoCo) take their numbers from :class:`GoalTaskSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from coe_mj.errors import ConfigError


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

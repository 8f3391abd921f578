"""coe-mj: a goal-reaching benchmark built around the Compositional Optimality Equation (COE).

Modules:
  boards     tabular gridworld boards (random, serpentine, text files) and BFS distances (paper §6.1)
  minplus    the (min,+) kernel that carries the COE product V(s,m)·V(m,g) in distance form
  tabular    Generalized Compositional Value Iteration, Bellman VI and COE-VI (paper §4.2, Algorithm 1)
  table1     the Table 1 metrics and table
  frames     pictures of value propagation per sweep
  cli        the ``coe-mj`` command
"""

__version__ = "0.1.0"

import envs as _envs  # noqa: E402,F401  (registers the coe_mj/... Gymnasium ids)

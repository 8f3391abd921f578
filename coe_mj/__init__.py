"""coe-mj: a goal-reaching benchmark built around the Compositional Optimality Equation (COE).

Layers, each importing only those below it:
  cli          the ``coe-mj`` command (top)
  experiments  sweeps, comparisons, Table 2, evaluation, audits, reports, the docs' results pages
  training     config, variants, the trainer, checkpoints, value diagnostics, videos
  (agents/, envs/: the agents and the environments, outside this package)
  tabular      boards, the (min,+) kernel, COE value iteration, Table 1
  artifacts    atomic writes and provenance; coe_base: the error type and device choice (ground)
"""

__version__ = "0.1.0"

import envs as _envs  # noqa: E402,F401  (registers the coe_mj/... Gymnasium ids)
from coe_base.errors import ConfigError  # noqa: E402,F401  (the error type users catch)

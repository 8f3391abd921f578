"""The ground layer of coe-mj: what ``envs/``, ``agents/`` and ``coe_mj/`` all use, importing none of them.

  errors   ConfigError, the one error type for bad user input (the CLI prints it on one line, exit 2)
  device   resolve_device, the torch device a run asks for
"""

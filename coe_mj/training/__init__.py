"""The trainer and what it reads and writes (paper §5, §6.2).

  config      TrainConfig (a docstring per field) and the smoke / fast / paper presets
  variants    the named configurations (the paper's form and the stabilised ones)
  protocol    what an agent class must provide to train here (``--algo package.module:Class``)
  trainer     the one training loop every agent shares: explore, collect, update, evaluate, log
  checkpoint  data-only checkpoints, resume, loading a trained policy
  values      value diagnostics: the critic's distance against the true steps, by bucket
  video       offscreen rollout videos
"""

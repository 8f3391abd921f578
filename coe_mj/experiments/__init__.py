"""The experiment layer: what the benchmark's jobs run on top of the trainer.

  sweep              grids of resumable runs on Ray (``coe-mj sweep``)
  compare            our agents against SB3's TD3/SAC+HER on one budget (``coe-mj compare``)
  table2             the paper's Table 2 and Figure 1 (``coe-mj table2``)
  evaluate           any policy on an env's fixed evaluation protocol (``coe-mj evaluate``)
  audit_composition  an in-sample COE critic's targets against the ground truth (``coe-mj audit composition``)
  audit_policy       a policy's first moves, failures and stall points (``coe-mj audit policy``)
  cap_gap            learned distances against the speed cap (``coe-mj audit cap-gap``)
  report             rliable statistics over run folders (``coe-mj report``)
  plots              learning curves, reports and value pictures
  site               the docs' results pages and results/README.md, from the committed JSON
"""

"""The tabular method (paper §4.2, §6.1): exact COE value iteration on gridworld boards.

  boards   boards (random n×n, serpentine corridors, text files) and their BFS distances
  minplus  the blocked (min,+) kernel: the COE product V(s,m)·V(m,g) in distance form
  vi       Generalized Compositional Value Iteration; Bellman VI and COE-VI (Algorithm 1)
  table1   the Table 1 metrics (sweeps to the optimal value and policy, by distance)
  frames   pictures of V(·, g) after each sweep
"""

"""Tabular COE-VI and Bellman VI against exact BFS distances (paper §4.2, §4.2.1, Table 1)."""

import math

import numpy as np
import pytest
import torch

from coe_base.errors import ConfigError
from coe_mj.tabular.boards import bfs_distances, parse_board, random_board, serpentine_board
from coe_mj.tabular.minplus import minplus
from coe_mj.tabular.table1 import run_table1
from coe_mj.tabular.vi import (
    AllStatesSubgoal,
    NextStateSubgoal,
    initial_distances,
    to_numpy_distances,
    value_iteration,
    values,
)

CPU = torch.device("cpu")


def run(board, rule_name, init="grounded"):
    rule = AllStatesSubgoal() if rule_name == "coe" else NextStateSubgoal(board, CPU)
    tables = []
    res = value_iteration(board, rule, init=init, device=CPU,
                          on_sweep=lambda k, d, inf: tables.append(to_numpy_distances(d, inf)))
    return res, tables


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("rule, init", [("coe", "grounded"), ("vi", "zero"), ("vi", "grounded")])
def test_converges_to_bfs_distances_for_every_pair(seed, rule, init):
    board = random_board(14, 0.3, seed)
    res, _ = run(board, rule, init)
    assert np.array_equal(to_numpy_distances(res.distances, res.inf), bfs_distances(board))


@pytest.mark.parametrize("seed", [0, 3])
def test_each_sweep_is_exact_exactly_where_the_theory_says(seed):
    """COE-VI after k sweeps: exact iff d <= 2^k, else still V = 0 (§4.2.1; shortest walks of at
    most 2^k moves). VI from zero: exact iff d <= k; from the grounded start: d <= k + 1."""
    board = random_board(16, 0.25, seed)
    dist = bfs_distances(board)
    reach = dist >= 0
    for rule, init, horizon in [("coe", "grounded", lambda k: 2 ** k),
                                ("vi", "zero", lambda k: k),
                                ("vi", "grounded", lambda k: k + 1)]:
        _, tables = run(board, rule, init)
        for k, d in enumerate(tables):
            near = reach & (dist <= horizon(k))
            assert np.array_equal(d[near], dist[near]), (rule, init, k)
            assert (d[~near] == -1).all(), (rule, init, k)


def test_coe_sweeps_are_ceil_log2_of_the_longest_distance():
    board = random_board(20, 0.3, 5)
    res, _ = run(board, "coe")
    assert res.sweeps == math.ceil(math.log2(bfs_distances(board).max()))


def naive_coe_values(v):
    """The paper's product as written: V2(s, g) = max_m V(s, m) V(m, g), in float64."""
    return (v[:, :, None] * v[None, :, :]).max(axis=1)


def test_distance_form_equals_the_float_max_times_product():
    board = random_board(8, 0.3, 4)
    gamma = 0.9
    d, inf = initial_distances(board, "grounded", CPU)
    v = values(d, inf, gamma)
    rule = AllStatesSubgoal()
    for _ in range(5):
        d = rule.compose(d, inf)
        v = naive_coe_values(v)
        np.testing.assert_allclose(values(d, inf, gamma), v, rtol=1e-12, atol=0)


@pytest.mark.parametrize("rule_name", ["coe", "vi"])
def test_fused_sweep_equals_the_generic_produce_subgoal_form(rule_name):
    board = random_board(10, 0.3, 2)
    rule = AllStatesSubgoal() if rule_name == "coe" else NextStateSubgoal(board, CPU)
    d, inf = initial_distances(board, "grounded", CPU)
    for _ in range(4):
        fused = rule.compose(d, inf)
        generic = super(type(rule), rule).compose(d, inf)
        assert torch.equal(fused, generic)
        d = fused


def test_long_distances_stay_exact_where_float32_underflows():
    board = serpentine_board(45)
    dist = bfs_distances(board)
    long = dist > 1000
    assert long.any()
    # gamma^d itself is unrepresentable: float32 underflows to 0 for these pairs
    assert (np.float32(0.9) ** dist[long].astype(np.float32) == 0).all()
    res, _ = run(board, "coe")
    assert np.array_equal(to_numpy_distances(res.distances, res.inf), dist)
    assert res.sweeps == math.ceil(math.log2(dist.max()))


def test_minplus_blocking_does_not_change_the_result():
    g = torch.Generator().manual_seed(0)
    a = torch.randint(0, 50, (37, 29), generator=g, dtype=torch.int16)
    b = torch.randint(0, 50, (29, 41), generator=g, dtype=torch.int16)
    a[torch.rand(a.shape, generator=g) < 0.7] = 16383  # mostly unknown: exercises block skipping
    a[:16, :] = 16383
    ref = (a[:, :, None].long() + b[None].long()).amin(1).clamp(max=16383).to(torch.int16)
    for br, bm in [(1, 1), (5, 7), (64, 64), (None, None)]:
        assert torch.equal(minplus(a, b, 16383, br, bm), ref)


def test_coe_from_zeros_is_refused():
    with pytest.raises(ConfigError, match="grounded"):
        value_iteration(random_board(5, 0.2, 0), AllStatesSubgoal(), init="zero")


def test_table1_rows_match_the_paper_columns():
    board = random_board(30, 0.3, 0)
    out = run_table1(board, distances=[2, 10, 25], pairs_per_distance=50, device="cpu")
    assert out["exact"] == {"vi": True, "coe": True}
    for row in out["rows"]:
        d = row["distance"]
        assert row["pairs"] > 0
        assert row["vi_value_steps"] == d
        assert row["coe_value_steps"] == math.ceil(math.log2(d))
        # the greedy policy is optimal once every value within d is exact
        assert row["coe_policy_steps"] <= math.ceil(math.log2(d))
        assert row["vi_policy_steps"] <= d
    assert [r["coe_value_steps"] for r in out["theory"]] == [7, 10, 14]


def test_greedy_policy_needs_a_step_cost_for_staying():
    # A corridor: "up" (the first move) stays put. In the product form V(x,x)·V(x,g) = V(x,g) staying
    # would tie with progress forever; with the step cost the policy is optimal as soon as the
    # neighbours' values are exact: d - 1 = 3 VI sweeps, 2 COE sweeps (exact up to 2^2 = 4).
    board = parse_board(".....\n")
    out = run_table1(board, distances=[4], pairs_per_distance=10, device="cpu")
    assert out["rows"][0]["pairs"] == 2
    assert out["rows"][0]["coe_policy_steps"] == 2
    assert out["rows"][0]["vi_policy_steps"] == 3

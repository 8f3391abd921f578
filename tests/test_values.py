"""Value diagnostics: exact errors for a critic that knows the truth, the probe set is fixed and
stratified, training records the diagnostics without changing training, and `coe-mj values`."""

import json

import numpy as np
import pytest

from coe_mj.cli import main
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import Trainer
from coe_mj.training.values import ValueProbe, bucket_of, first_epoch_under, success_by_distance, value_rows
from envs.adapter import make_adapter

GAMMA = 0.98


class OracleAgent:
    """``V = γ^(d + shift)`` exactly: the truth, shifted by a number of steps."""

    gamma = GAMMA

    def __init__(self, adapter, shift=0.0):
        self.adapter, self.shift = adapter, shift

    def value(self, state, goal):
        d = self.adapter.true_steps(state, goal)
        return GAMMA ** (d + self.shift)


@pytest.mark.parametrize("shift, err, over", [(0.0, 0.0, 0.0), (-0.5, -0.5, 1.0), (3.0, 3.0, 0.0)])
def test_probe_errors_are_exact_for_an_oracle(shift, err, over):
    adapter = make_adapter("coe_mj/ContinuousGrid-v0")
    probe = ValueProbe.for_adapter(adapter)
    for row in probe.report(OracleAgent(adapter, shift), adapter):
        assert row["pairs"] == 40
        assert row["mean_error_steps"] == pytest.approx(err, abs=1e-6)
        assert row["mean_abs_error_steps"] == pytest.approx(abs(err), abs=1e-6)
        assert row["over_bound_fraction"] == over


def test_probe_is_fixed_and_stratified():
    adapter = make_adapter("coe_mj/PointMassGrid-v0")
    a, b = ValueProbe.for_adapter(adapter), ValueProbe.for_adapter(adapter)
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.goals, b.goals)
    np.testing.assert_array_equal(a.steps, adapter.true_steps(a.starts, a.goals))
    counts = np.bincount(bucket_of(a.steps, a.edges), minlength=len(a.edges) - 1)
    assert list(counts) == [40] * (len(a.edges) - 1)


def test_the_maze_probe_computed_in_chunks_is_the_probe_of_all_draws():
    """The maze probe stops computing geodesics once every bucket is full; the pairs it keeps are the
    ones the distances of all 3,000 draws would give (the first 40 per bucket in draw order)."""
    from coe_mj.training.values import PROBE_SEED, bucket_edges

    adapter = make_adapter("PointMaze_UMaze-v3")
    probe = ValueProbe.for_adapter(adapter)
    rng = np.random.default_rng(PROBE_SEED)
    p, g = adapter.sample_positions(rng, 3_000), adapter.sample_positions(rng, 3_000)
    d = adapter.true_steps(p, g)
    edges = bucket_edges(adapter.env_id)
    b = bucket_of(d, edges)
    keep = np.sort(np.concatenate([np.flatnonzero(b == i)[:40] for i in range(len(edges) - 1)]))
    np.testing.assert_array_equal(probe.starts, p[keep])
    np.testing.assert_array_equal(probe.goals, g[keep])
    np.testing.assert_array_equal(probe.steps, d[keep])
    assert keep.max() < 1_000  # the early stop did save geodesics here (799 draws fill the U-maze's buckets)


def test_rows_and_success_by_distance_by_hand():
    steps = np.array([1, 4, 5, 12])
    value = GAMMA ** np.array([1.0, 6.0, 3.0, 12.0])
    rows = value_rows(value, steps, (1, 5, 20), GAMMA)
    assert rows[0]["pairs"] == 2 and rows[0]["mean_error_steps"] == pytest.approx(1.0)
    assert rows[0]["mean_abs_error_steps"] == pytest.approx(1.0) and rows[0]["over_bound_fraction"] == 0.0
    assert rows[1]["mean_error_steps"] == pytest.approx(-1.0) and rows[1]["over_bound_fraction"] == 0.5
    by = success_by_distance(np.array([True, False, True, True]), np.array([1, 4, 7, 99]), (1, 5, 20))
    assert [r["pairs"] for r in by] == [2, 2] and [r["success_rate"] for r in by] == [0.5, 1.0]


def test_first_epoch_under():
    m = [{"epoch": e, "values": [{"distance_low": 1, "distance_high": 5, "mean_abs_error_steps": x}]}
         for e, x in ((1, 3.0), (2, 0.9), (3, 1.5))]
    assert first_epoch_under(m, 1.0) == [{"distance_low": 1, "distance_high": 5, "first_epoch_under": 2}]
    assert first_epoch_under(m, 0.5)[0]["first_epoch_under"] is None


def _small(**kw):
    return preset_config("smoke", env_kwargs={"half_size": 4.0}, epochs=2, updates_per_epoch=100,
                         steps_per_epoch=500, **kw)


def test_training_records_diagnostics_and_they_do_not_change_training(tmp_path):
    on = Trainer(_small(algo="coe-ddpg"), tmp_path / "on")
    on.run()
    off = Trainer(_small(algo="coe-ddpg", value_diagnostics=False), tmp_path / "off")
    off.run()
    row = on.state.metrics[-1]
    assert len(row["values"]) == len(on.probe.edges) - 1
    assert sum(r["pairs"] for r in row["eval_success_by_distance"]) == on.cfg.eval_episodes
    strip = {"values", "eval_success_by_distance", "wall_seconds", "steps_per_second", "updates_per_second"}
    for a, b in zip(on.state.metrics, off.state.metrics, strict=True):
        assert {k: v for k, v in a.items() if k not in strip} == \
            {k: v for k, v in b.items() if k not in strip}


def test_values_command(tmp_path, capsys):
    runs = []
    for algo in ("ddpg", "coe-ddpg"):
        tr = Trainer(_small(algo=algo), tmp_path / algo)
        tr.run()
        runs.append(str(tmp_path / algo))
    out = tmp_path / "pics"
    assert main(["values", *runs, "--json", str(tmp_path / "v.json"), "--out", str(out)]) == 0
    rows = json.loads((tmp_path / "v.json").read_text())
    assert len(rows) == 2 * 5
    keys = {"distance_low", "distance_high", "pairs", "mean_error_steps", "mean_abs_error_steps",
            "over_bound_fraction", "first_epoch_under"}
    assert all(keys <= set(r) for r in rows)
    assert (out / "ddpg_values.png").is_file() and (out / "value_error.png").is_file()
    assert "first epoch |error| < 1" in capsys.readouterr().out


def test_values_command_bad_input(tmp_path, capsys):
    assert main(["values", str(tmp_path)]) == 2
    assert "not a training run folder" in capsys.readouterr().err
    tr = Trainer(_small(algo="ddpg"), tmp_path / "r")
    tr.run()
    assert main(["values", str(tmp_path / "r"), "--epoch", "9"]) == 2
    assert "--epoch 9 is not in" in capsys.readouterr().err
    assert main(["values", str(tmp_path / "r"), "--threshold", "0"]) == 2


def test_deep_table1_groups_seeds_of_a_variant():
    from pathlib import Path

    from coe_mj.experiments.values_report import deep_table1, run_group

    assert run_group(Path("runs/coe-ddpg-bounded-seed12")) == "coe-ddpg-bounded"
    rows = [{"group": g, "distance_low": 1, "distance_high": 5, "first_epoch_under": f}
            for g, f in (("a", 2), ("a", None), ("b", 7))]
    table = deep_table1(rows, 1.0)
    assert "| 1-4 | 2, — | 7 |" in table and "< 1 steps" in table

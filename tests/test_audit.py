"""coe-mj audit composition: where an in-sample critic's over-estimation comes from."""

from __future__ import annotations

import importlib
import json

import pytest

from coe_mj.cli import main
from coe_mj.training.config import preset_config
from coe_mj.training.trainer import train


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("audit")
    small = dict(env="coe_mj/ContinuousGrid-v0", her="future", epochs=1, tensorboard=False,
                 env_kwargs={"half_size": 5.0})
    train(preset_config("smoke", algo="ddpg", **small), base / "ddpg")
    train(preset_config("smoke", algo="coe-ddpg", subgoals="in-sample", composition="max", **small),
          base / "insample")
    return base


def test_audit_of_an_in_sample_run_and_a_bellman_run(runs, tmp_path, capsys):
    out = tmp_path / "audit.json"
    assert main(["audit", "composition", str(runs / "ddpg"), str(runs / "insample"), "--batches", "3",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    ddpg, coe = rows
    assert "rows" not in ddpg and ddpg["bellman_target_all_rows"]["rows"] > 0  # no subgoals: Bellman only
    assert coe["rows"] > 0
    for key in ("bellman_target", "first_factor", "second_factor", "composed", "target"):
        assert 0.0 <= coe[key]["over_bound_fraction"] <= 1.0
    # the max can only raise the target: never further from over-estimating than Bellman's own
    assert coe["target"]["mean_error_steps"] <= coe["bellman_target"]["mean_error_steps"] + 1e-9
    assert 0.0 <= coe["composition_wins_fraction"] <= 1.0
    assert "the composition wins the max" in capsys.readouterr().out


def test_audit_refuses_bad_input(runs, tmp_path, capsys):
    assert main(["audit", "composition", str(tmp_path / "nothing"), "--batches", "2"]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["audit", "composition", str(runs / "ddpg"), "--batches", "0"]) == 2
    assert "--batches must be >= 1, got 0" in capsys.readouterr().err


def test_cap_gap_per_bucket(runs, capsys):
    mod = importlib.import_module("coe_mj.experiments.cap_gap")
    learned, true, edges = mod.cap_gaps(runs / "ddpg")
    assert len(learned) == len(true) == len(edges) - 1
    # the cap is a lower bound on steps: the truth never sits below it (beyond the slack of one step)
    assert any(t is not None for t in true) and all(t >= -1.0 for t in true if t is not None)
    assert main(["audit", "cap-gap", str(runs / "ddpg")]) == 0 and "learned − cap" in capsys.readouterr().out

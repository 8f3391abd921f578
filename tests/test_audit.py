"""scripts/audit_composition.py: where an in-sample critic's over-estimation comes from."""

from __future__ import annotations

import json

import pytest

from coe_mj.config import preset_config
from coe_mj.train import train


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("audit")
    small = dict(env="coe_mj/ContinuousGrid-v0", her="future", epochs=1, tensorboard=False,
                 env_kwargs={"half_size": 5.0})
    train(preset_config("smoke", algo="ddpg", **small), base / "ddpg")
    train(preset_config("smoke", algo="coe-ddpg", subgoals="in-sample", composition="max", **small),
          base / "insample")
    return base


def test_audit_of_an_in_sample_run_and_a_bellman_run(runs, tmp_path, capsys, load_script):
    audit = load_script("audit_composition")
    out = tmp_path / "audit.json"
    assert audit.main([str(runs / "ddpg"), str(runs / "insample"), "--batches", "3", "--json", str(out)]) == 0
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


def test_audit_refuses_bad_input(runs, tmp_path, capsys, load_script):
    audit = load_script("audit_composition")
    assert audit.main([str(tmp_path / "nothing"), "--batches", "2"]) == 2
    assert "error" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        audit.main([str(runs / "ddpg"), "--batches", "0"])


def test_cap_gap_per_bucket(runs, capsys, load_script):
    mod = load_script("cap_gap")
    learned, true, edges = mod.cap_gaps(runs / "ddpg")
    assert len(learned) == len(true) == len(edges) - 1
    # the cap is a lower bound on steps: the truth never sits below it (beyond the slack of one step)
    assert any(t is not None for t in true) and all(t >= -1.0 for t in true if t is not None)
    assert mod.main([str(runs / "ddpg")]) == 0 and "learned − cap" in capsys.readouterr().out

"""Every named variant and built-in algorithm trains as it did when ``tests/golden.json`` was recorded
(``tests/golden.py`` says how): bit for bit on the CPU model that recorded it; on another, the one
epoch's losses within 5% (per-CPU rounding of the matrix products makes the runs part after that)."""

from __future__ import annotations

import json

import pytest
import torch

from coe_mj.artifacts import cpu_model
from tests.golden import GOLDEN, cases, run_case

RECORD = json.loads(GOLDEN.read_text())


def test_the_record_covers_every_variant_and_algorithm():
    assert set(RECORD["runs"]) == {f"{v} on {e}" for v, e in cases()}


@pytest.mark.parametrize("case", sorted(RECORD["runs"]))
def test_training_is_as_recorded(case):
    variant, _, env = case.partition(" on ")
    torch.set_num_threads(1)
    got, want = run_case(variant, env), RECORD["runs"][case]
    if cpu_model() == RECORD["cpu_model"]:
        assert got == want
        return
    assert [set(r) for r in got] == [set(r) for r in want]
    for g, w in zip(got, want, strict=True):
        for k, v in w.items():
            if k.endswith("_loss") and isinstance(v, float):
                assert g[k] == pytest.approx(v, rel=0.05), k

"""The config by component (#40 item 5): the protocol at ``TrainConfig``'s top level, one small group per
component validated where it is defined, flat keys wherever a person or a file names a field, and every
committed config still loading as it was saved."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import pytest

from coe_base.errors import ConfigError
from coe_mj.training.components import COESwitches, Experimental, Exploration, Networks, Planning
from coe_mj.training.config import (
    FIELD_TYPES,
    GROUP_OF,
    GROUPS,
    TrainConfig,
    apply_overrides,
    normalised,
    preset_config,
)

ROOT = Path(__file__).resolve().parents[1]

#: every field name a config.json has held since the groups (63, the same as before them; 64 with
#: critic_layer_norm, added after)
FLAT = set(FIELD_TYPES)


def test_the_top_level_is_the_protocol_and_at_most_thirty_fields():
    top = [f.name for f in dataclasses.fields(TrainConfig)]
    assert len(top) <= 30
    assert set(GROUPS) <= set(top)
    # the regrouping's 63 (none lost or added by it), critic_layer_norm and eval_actor_average_updates
    assert len(FLAT) == 65
    grouped = [f.name for g in GROUPS.values() for f in dataclasses.fields(g)]
    assert len(set(top) - set(GROUPS)) + len(grouped) == 65  # no flat name in two places
    assert FIELD_TYPES["hidden"] == "int" and FIELD_TYPES["agent_kwargs"].startswith("dict")
    for group in GROUPS.values():
        assert dataclasses.is_dataclass(group) and callable(group.validate)
        assert group.__dataclass_params__.frozen  # a copy of a config shares its groups safely


def test_a_config_is_flat_on_disk_and_grouped_in_memory():
    cfg = preset_config("smoke", env="PointMaze_UMaze-v3", algo="coe-ddpg", subgoals="in-sample",
                        hidden=32, planner="landmarks", stall_window=7).validate()
    assert (cfg.coe.subgoals, cfg.net.hidden, cfg.planning.planner, cfg.experimental.stall_window) == \
        ("in-sample", 32, "landmarks", 7)
    flat = cfg.to_dict()
    assert set(flat) == FLAT and flat["hidden"] == 32 and flat["stall_window"] == 7
    assert TrainConfig.from_dict(json.loads(json.dumps(flat))) == cfg
    # a group given as its own dict reads the same
    nested = {k: v for k, v in flat.items() if k not in GROUP_OF} | {"net": dataclasses.asdict(cfg.net)}
    assert TrainConfig.from_dict({**nested, **{k: flat[k] for k in GROUP_OF if GROUP_OF[k] != "net"}}) == cfg


def test_set_and_replace_take_flat_names_and_copies_do_not_alias():
    base = preset_config("smoke")
    cfg = apply_overrides(base, ["critics=2", "random_action_prob=0.3", "planner_landmarks=12", "epochs=2"])
    assert (cfg.net.critics, cfg.explore.random_action_prob, cfg.planning.planner_landmarks, cfg.epochs) == \
        (2, 0.3, 12, 2)
    assert (base.net.critics, base.explore.random_action_prob, base.epochs) == (1, 0.0, 4)
    assert cfg.replace(hidden=16).net.hidden == 16 and cfg.net.hidden == 64
    with pytest.raises(ConfigError, match="unknown config field 'hiden'"):
        apply_overrides(base, ["hiden=3"])
    with pytest.raises(ConfigError, match=r"unknown config field\(s\) \['hiden'\]"):
        base.replace(hiden=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.net.hidden = 3  # type: ignore[misc]


def test_a_grouped_name_read_at_the_top_says_where_it_lives():
    with pytest.raises(AttributeError, match=r"cfg\.net\.hidden"):
        preset_config("smoke").hidden  # noqa: B018
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        preset_config("smoke").nonsense  # noqa: B018


@pytest.mark.parametrize(("group", "bad", "words"), [
    (Networks, dict(critics=3), "critics must be 1 or 2"),
    (Networks, dict(lr_actor=0.0), "lr_actor must be > 0"),
    (COESwitches, dict(composition="min"), "unknown composition 'min'"),
    (COESwitches, dict(expectile=1.0), "expectile must be in"),
    (Exploration, dict(random_action_prob=1.5), "random_action_prob must be in"),
    (Planning, dict(planner_landmarks=1), "planner_landmarks must be an integer >= 2"),
    (Experimental, dict(stall_escape_action="gaussian"), "unknown stall_escape_action 'gaussian'"),
])
def test_each_group_checks_its_own_fields(group, bad, words):
    args = {Networks: ("ddpg", False), COESwitches: ("future",), Exploration: ("ddpg", False),
            Planning: (), Experimental: ("ddpg", "coe_mj/ContinuousGrid-v0", False)}[group]
    group().validate(*args)  # the defaults pass
    with pytest.raises(ConfigError, match=words):
        group(**bad).validate(*args)
    field = next(iter(bad))  # and the whole config reports the same, by the flat name
    with pytest.raises(ConfigError, match=field):
        preset_config("smoke", her="future", **bad).validate()


def _committed_configs() -> list[tuple[str, dict]]:
    """Every training config committed in the repository: a ``config.json`` file, or a dict inside a
    committed result that holds a run's config (``algo``, ``env``, ``hidden`` and ``gamma``)."""
    files = subprocess.run(["git", "ls-files", "*.json"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    found: list[tuple[str, dict]] = []

    def walk(x, where):
        if isinstance(x, dict):
            if {"algo", "env", "hidden", "gamma"} <= set(x):
                found.append((where, x))
            for v in x.values():
                walk(v, where)
        elif isinstance(x, list):
            for v in x:
                walk(v, where)

    for f in files:
        try:
            walk(json.loads((ROOT / f).read_text()), f)
        except ValueError:
            continue
    return found


def test_every_committed_config_loads_as_it_was_saved():
    configs = _committed_configs()
    assert configs, "no committed config found"
    for where, saved in configs:
        cfg = TrainConfig.from_dict(saved)
        assert {k: v for k, v in cfg.to_dict().items() if k in saved} == \
            {k: v for k, v in normalised(saved).items() if k in saved}, where
        for k, v in saved.items():
            assert cfg.to_dict()[k] == v, (where, k)


def test_a_config_saved_before_the_groups_and_before_later_fields_loads():
    """A flat config of the oldest form: no ``fused_adam``, no ``generator_training`` (they then ran
    the per-tensor Adam loop and always trained the Generator), an old field name."""
    old = {k: v for k, v in preset_config("smoke").to_dict().items()
           if k not in ("fused_adam", "generator_training", "detour_set_pairs")}
    old["eval_detour_pairs"] = 0
    cfg = TrainConfig.from_dict(old)
    assert cfg.net.fused_adam is False and cfg.coe.generator_training == "always"
    assert cfg.detour_set_pairs == 0


def test_the_configuration_reference_names_every_field_with_its_docstring():
    from coe_mj.training.config_reference import field_docs, markdown

    page = markdown("<!-- generated -->")
    for name in FLAT:
        assert f"`{name}` (default " in page, name
    for cls in (TrainConfig, *GROUPS.values()):
        docs = field_docs(cls)
        assert set(docs) == {f.name for f in dataclasses.fields(cls)}, cls  # every field documented
    assert "``" not in page and ":mod:" not in page  # Markdown, not reST
    committed = (ROOT / "docs" / "reference" / "config.md").read_text()
    assert committed.split("\n", 3)[3] == page.split("\n", 3)[3]  # coe-mj site wrote it from this code

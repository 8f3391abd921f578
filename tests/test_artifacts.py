"""Atomic writes: the whole file or nothing, with ordinary permissions, and provenance."""

import os
import stat

import pytest

from coe_mj.artifacts import (
    ROOT,
    atomic_write_bytes,
    atomic_write_json,
    portable,
    provenance,
    relative_to_repository,
)


def test_atomic_write_replaces_the_file_with_umask_permissions(tmp_path):
    path = tmp_path / "sub" / "a.json"
    atomic_write_json(path, {"x": 1})
    atomic_write_bytes(path, b"second")
    assert path.read_bytes() == b"second"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in path.parent.iterdir()] == ["a.json"]  # no temporary file left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "a.json"
    atomic_write_bytes(path, b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(path, "not bytes")  # type: ignore[arg-type]
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_provenance_names_command_revision_and_machine():
    prov = provenance()
    assert set(prov) == {"command", "git_revision", "machine"} and prov["command"]


def test_paths_under_the_repository_are_recorded_relative_to_it():
    assert relative_to_repository(f"compare --out {ROOT}/results/x") == "compare --out results/x"
    assert relative_to_repository(f"cd {ROOT} && make") == "cd . && make"
    assert relative_to_repository(f"{ROOT}ly/x") == f"{ROOT}ly/x"  # another folder that starts the same
    assert relative_to_repository("--out /elsewhere/x") == "--out /elsewhere/x"  # not ours to change


@pytest.mark.parametrize("text, want", [
    ("bench --against /tmp/mj401 --json b.json", "bench --against $TMPDIR/mj401 --json b.json"),
    ("--json /work/logs/pa_large.json --md x.md", "--json .../logs/pa_large.json --md x.md"),
    ("/work/wt-runs2/results/her_umaze_field/runs/a", "results/her_umaze_field/runs/a"),
    ("see https://github.com/a/b: 4.6 ms/update, runs/x/y, 1/2 /s", None),  # none of these is a path
    ("python /usr/bin/x", "python /usr/bin/x"),
])
def test_portable_text_names_no_path_of_this_machine(text, want):
    assert portable(text) == (text if want is None else want)
    assert portable(f"--out {ROOT}/results/y") == "--out results/y"

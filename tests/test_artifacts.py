"""Atomic writes: the whole file or nothing, with ordinary permissions, and provenance."""

import os
import stat

import pytest

from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, provenance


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

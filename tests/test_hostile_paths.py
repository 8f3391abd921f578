"""Every path a command reads or writes, given the wrong kind of thing (a regular file where a folder
goes, a folder where a file goes, a path under a file, a file that is not what it should be): one line
on stderr and exit status 2, never a traceback, and nothing written."""

from __future__ import annotations

import pytest

from coe_mj.cli import main

GRID = "coe_mj/ContinuousGrid-v0"

#: (arguments with {file} a text file, {dir} an empty folder, {tmp} the test's folder; words of the error)
CASES = [
    (["train", "--preset", "smoke", "--out", "{file}/run"], "is a file, not a folder"),
    (["train", "--resume", "{file}"], "no config.json"),
    (["train", "--resume", "{dir}"], "no config.json"),
    (["video", "--env", GRID, "--policy", "{file}", "--out", "{tmp}/v.mp4"], "cannot be read"),
    (["video", "--env", GRID, "--policy", "{dir}", "--out", "{tmp}/v.mp4"], "checkpoint"),
    (["video", "--env", GRID, "--episodes", "1", "--out", "{file}/v.mp4"], "cannot write"),
    (["video", "--env", GRID, "--out", "{dir}"], "--out must name an .mp4 file"),
    (["evaluate", "--env", GRID, "--policy", "{file}"], "cannot be read"),
    (["evaluate", "--env", GRID, "--policy", "{dir}"], "checkpoint"),
    (["evaluate", "--env", GRID, "--policy", "straight", "--episodes", "2", "--json", "{file}/e.json"],
     "cannot write"),
    (["evaluate", "--env", GRID, "--policy", "straight", "--episodes", "2", "--json", "{dir}"],
     "cannot write"),
    (["values", "{file}"], "no config.json"),
    (["values", "{dir}"], "no config.json"),
    (["report", "{file}"], "{file}"),
    (["report", "{dir}"], "{dir}"),
    (["audit", "policy", "{file}"], "no config.json"),
    (["audit", "composition", "{dir}"], "no config.json"),
    (["audit", "cap-gap", "{file}"], "cannot be read (truncated or corrupt?): not a torch archive"),
    (["tabular", "--board", "{dir}"], "is not a regular file"),
    (["tabular", "--board", "{file}"], "board"),
    (["tabular", "--board", "{board}", "--distances", "2", "--json", "{file}/t.json"], "cannot write"),
    (["tabular", "--board", "{board}", "--distances", "2", "--json", "{dir}"], "cannot write"),
    (["sweep", "--spec", "{file}", "--out", "{tmp}/s"], "{file}"),
    (["sweep", "--spec", "{dir}", "--out", "{tmp}/s"], "{dir}"),
    (["sweep", "--seeds", "1", "--preset", "smoke", "--out", "{file}/s"], "cannot write"),
    (["compare", "--env", GRID, "--preset", "smoke", "--seeds", "1", "--out", "{file}/c"],
     "cannot write"),
    (["table2", "--preset", "smoke", "--seeds", "1", "--summarise-only", "--out", "{file}/t"],
     "cannot write"),
    (["site", "--root", "{file}", "--check"], "no results/index.toml"),
    (["upgrade-checkpoint", "{file}", "--trusted"], "{file}"),
    (["upgrade-checkpoint", "{dir}", "--trusted"], "checkpoint"),
]


@pytest.mark.parametrize("args, words", CASES,
                         ids=[" ".join(a[:2]) + f" {i}" for i, (a, _) in enumerate(CASES)])
def test_a_hostile_path_is_one_line(tmp_path, capsys, args, words):
    paths = {"file": tmp_path / "afile", "dir": tmp_path / "adir", "board": tmp_path / "board.txt",
             "tmp": tmp_path}
    paths["file"].write_text("x = [\nnot what it should be\n")
    paths["dir"].mkdir()
    paths["board"].write_text("....\n.#..\n....\n")
    before = sorted(tmp_path.rglob("*"))
    rc = main([a.format(**paths) for a in args])
    err = capsys.readouterr().err
    assert rc == 2, (args, rc, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert words.format(**paths) in err, err
    assert sorted(tmp_path.rglob("*")) == before  # nothing written

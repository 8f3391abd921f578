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


# ---- the fuzz: every path argument, every hostile kind of path, the real file code running --------------

#: commands with one path slot ``{P}``; the kinds of hostile path that slot gets (``read``: an input that
#: must exist and be the right thing; ``file``/``folder``: an output a file or folder is made at)
READ = ("missing", "folder", "garbage", "empty", "device", "under-file", "loop", "dangling", "too-long")
WRITE_FILE = ("folder", "under-file", "loop-under", "too-long", "device-folder")  # (a link is replaced)
WRITE_FOLDER = ("under-file", "device", "too-long", "loop-under")
SLOTS = [
    (["train", "--resume", "{P}"], READ),
    (["video", "--env", GRID, "--policy", "{P}", "--out", "{tmp}/v.mp4"], READ),
    (["evaluate", "--env", GRID, "--policy", "{P}"], tuple(k for k in READ if k != "missing")),
    (["values", "{P}"], READ),
    (["report", "{P}"], READ),
    (["audit", "policy", "{P}"], READ),
    (["audit", "composition", "{P}"], READ),
    (["audit", "cap-gap", "{P}"], READ),
    (["tabular", "--board", "{P}"], READ),
    (["sweep", "--spec", "{P}", "--out", "{tmp}/s"], READ),
    (["site", "--root", "{P}", "--check"], READ),
    (["upgrade-checkpoint", "{P}", "--trusted"], READ),
    (["train", "--preset", "smoke", "--out", "{P}"], WRITE_FOLDER),
    (["video", "--env", GRID, "--episodes", "1", "--out", "{P}"], WRITE_FILE),
    (["evaluate", "--env", GRID, "--policy", "straight", "--episodes", "2", "--json", "{P}"], WRITE_FILE),
    (["tabular", "--board", "{tmp}/board.txt", "--distances", "2", "--json", "{P}"], WRITE_FILE),
    (["sweep", "--seeds", "1", "--preset", "smoke", "--out", "{P}"], WRITE_FOLDER),
]


def hostile(kind: str, tmp, suffix: str = "") -> str:
    """A path of ``kind`` under the folder ``tmp`` (made here), its name ending in ``suffix``."""
    (tmp / "afile").write_text("x = [\nnot what it should be\n")
    if kind == "missing":
        return str(tmp / "nothing-here")
    if kind == "folder":
        (tmp / f"adir{suffix}").mkdir()
        return str(tmp / f"adir{suffix}")
    if kind == "garbage":
        (tmp / "junk").write_bytes(bytes(range(256)) * 4)
        return str(tmp / "junk")
    if kind == "empty":
        (tmp / "empty").write_bytes(b"")
        return str(tmp / "empty")
    if kind in ("device", "device-folder"):
        return "/dev/null" if kind == "device" else f"/dev/null/x{suffix}"
    if kind == "under-file":
        return str(tmp / "afile" / f"x{suffix}")
    if kind in ("loop", "loop-under"):
        (tmp / "loop").symlink_to(tmp / "loop")
        return str(tmp / "loop") if kind == "loop" else str(tmp / "loop" / f"x{suffix}")
    if kind == "dangling":
        (tmp / "dangling").symlink_to(tmp / "no-such-target")
        return str(tmp / "dangling")
    if kind == "too-long":
        return str(tmp / ("n" * 300 + suffix))
    raise AssertionError(kind)


def fuzz_cases():
    from hypothesis import strategies as st

    return st.integers(0, len(SLOTS) - 1).flatmap(
        lambda i: st.tuples(st.just(i), st.sampled_from(SLOTS[i][1])))


def test_fuzz_every_path_argument_with_every_hostile_kind_is_one_line(tmp_path_factory):
    """Hypothesis draws (command, kind of path); the command runs for real (no stubs) and must end with
    exit 2, one line on stderr, and nothing written outside the hostile path's own set-up."""
    import contextlib
    import io

    from hypothesis import HealthCheck, given, settings

    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(fuzz_cases())
    def check(case):
        i, kind = case
        args, _ = SLOTS[i]
        tmp = tmp_path_factory.mktemp("h")
        (tmp / "board.txt").write_text("....\n.#..\n....\n")
        p = hostile(kind, tmp, ".mp4" if args[0] == "video" and "--out" in args[-2:] else "")
        before = sorted(tmp.rglob("*"))
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            rc = main([a.format(P=p, tmp=tmp) for a in args])
        text = err.getvalue()
        assert rc == 2, (args, kind, p, rc, text)
        assert "Traceback" not in text and len(text.strip().splitlines()) == 1, (args, kind, text)
        assert sorted(tmp.rglob("*")) == before, (args, kind)

    check()

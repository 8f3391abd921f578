"""The pages made from the committed results: they match their JSON byte for byte, the index lists every
results folder, the docs build with ``mkdocs build --strict``, and the README stays the front door."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from coe_mj.cli import build_parser, main
from coe_mj.experiments import site

ROOT = Path(__file__).resolve().parent.parent


def test_generated_pages_match_the_committed_results(capsys):
    assert main(["site", "--check"]) == 0, capsys.readouterr().out


def test_a_page_that_drifts_from_its_json_is_named(tmp_path, capsys):
    root = tmp_path / "repo"
    shutil.copytree(ROOT / "results", root / "results", ignore=shutil.ignore_patterns("runs", "*.mp4"))
    (root / "docs").mkdir()
    (root / "README.md").write_text(f"# x\n\n{site.HEADLINE[0]}\n{site.HEADLINE[1]}\n")
    assert main(["site", "--root", str(root)]) == 0
    assert main(["site", "--root", str(root), "--check"]) == 0
    page = root / "docs" / "results" / "umaze.md"
    page.write_text(page.read_text().replace("0.86", "0.87"))
    capsys.readouterr()
    assert main(["site", "--root", str(root), "--check"]) == 1
    assert "docs/results/umaze.md" in capsys.readouterr().out


def test_the_index_lists_every_results_folder():
    index = {k: v for k, v in tomllib.loads((ROOT / "results" / "index.toml").read_text()).items()
             if k not in site.LAYOUT}
    folders = {p.name for p in (ROOT / "results").iterdir() if p.is_dir()}
    benches = {p.stem for p in (ROOT / "results").glob("*.json")}
    assert set(index) == folders | benches
    readme = (ROOT / "results" / "README.md").read_text()
    for name in folders:
        assert f"[{name}]({name}/)" in readme, name
    for name in benches:
        assert f"[{name}.json]({name}.json)" in readme, name
    # and every folder is linked from a docs results page
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "results").glob("*.md"))
    for name in folders:
        assert f"## {name}\n" in pages and f"](../results-data/{name}/" in pages, name


def test_an_unlisted_folder_is_one_line(tmp_path, capsys):
    root = tmp_path / "repo"
    (root / "results" / "new_run").mkdir(parents=True)
    (root / "results" / "index.toml").write_text("")
    assert main(["site", "--root", str(root), "--check"]) == 2
    err = capsys.readouterr().err
    assert "not listed ['new_run']" in err and len(err.strip().splitlines()) == 1


def test_commands_of_earlier_versions_read_as_today_s():
    assert site.modern("compare_her.py --env X --out /work/main/results/her_x") == \
        "coe-mj compare --env X --out results/her_x"
    assert site.modern("reproduce_table2.py --seeds 8") == "coe-mj table2 --seeds 8"
    assert site.modern("bench_envs.py") == "python scripts/bench_envs.py"


def test_the_cli_reference_has_every_subcommand():
    text = site.cli_reference(build_parser)
    for name in ("tabular", "train", "video", "demo", "values", "sweep", "report", "compare", "table2",
                 "evaluate", "audit", "site", "upgrade-checkpoint"):
        assert f"## coe-mj {name}\n" in text
    for kind in ("policy", "composition", "cap-gap"):
        assert f"### coe-mj audit {kind}\n" in text


def test_the_docs_build_strictly(tmp_path):
    mkdocs = Path(sys.executable).with_name("mkdocs")
    if not mkdocs.exists():
        pytest.fail("mkdocs is not installed: bash scripts/setup.sh installs the docs extra")
    r = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                       capture_output=True, text=True, timeout=300,
                       env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "site" / "results" / "umaze" / "index.html").is_file()
    assert (tmp_path / "site" / "results-data" / "her_umaze" / "her.json").is_file()


def test_the_readme_is_the_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    assert "    bash scripts/setup.sh && .venv/bin/coe-mj demo\n" in text
    assert "    bash scripts/setup.sh && .venv/bin/python -m pytest -q\n" in text
    assert (ROOT / ".ci" / "run").read_text().rstrip().endswith(".venv/bin/python -m pytest -q")


def test_a_partial_comparison_says_which_runs_it_lacks():
    """A comparison written with ``--summarise-only`` names the runs it was written without."""
    d = {"env": "PointMaze_Large-v3", "steps": 400_000, "straight_line_success": 0.5,
         "curves": {"ddpg+her": [[[8000, 0.4]], [[8000, 0.6]]], "sb3-tqc+her": [[[8000, 0.3]]]},
         "summary": {v: {"final_success_mean": m, "final_success_per_seed": [m], "mean_over_evals": m,
                         "steps_to_50": [None], "steps_to_90": [None], "wall_seconds_mean": 60.0}
                     for v, m in (("ddpg+her", 0.5), ("sb3-tqc+her", 0.3))},
         "missing_runs": ["sb3-tqc+her-seed1"], "command": "compare.py --summarise-only",
         "git_revision": "abc"}
    entry = site.Entry("x", Path("x"), "q")
    site._compare(entry, d, "x/her.json")
    assert entry.seeds == "2" and entry.headline.startswith("final success: ddpg+her 0.50")
    text = "\n".join(entry.sections)
    assert "before 1 run(s) had finished (sb3-tqc+her-seed1)" in text and "| sb3-tqc+her | 0.30 |" in text


def test_planner_evaluations_get_a_table_per_run_and_the_mean_per_setting():
    """``coe-mj evaluate --planner`` files: a row per run and setting with the actor alone beside the
    planner, and the means per setting in the headline."""
    def file(run: str, k: int, actor: float, planned: float) -> dict:
        return {"env": "PointMaze_Large-v3", "policy": f"results/x/runs/{run}", "pairs": "fixed",
                "eval_success_rate": planned, "eval_success_detour": planned / 2,
                "actor_alone": {"eval_success_rate": actor, "eval_success_detour": actor / 2},
                "planner": {"planner_landmarks": k, "planner_max_steps": 40.0, "planner_replan": "step",
                            "planner_seconds_per_step": 0.0012},
                "command": f"coe-mj evaluate --policy results/x/runs/{run} --planner", "git_revision": "abc"}

    runs = [(Path(f"{r}_{k}.json"), file(r, k, a, b)) for r, k, a, b in
            (("qrl+her-seed2", 100, 0.6, 0.5), ("qrl+her-seed3", 100, 0.8, 0.6),
             ("qrl+her-seed2", 50, 0.6, 0.7))]
    entry = site.Entry("x", Path("x"), "q")
    site._planned_evaluations(entry, runs)
    assert entry.seeds == "2" and entry.command == "coe-mj evaluate --policy results/x/runs/RUN --planner"
    assert entry.headline == ("100 landmarks, cut 40, step (fixed, 2 runs): actor 0.70, planner 0.55; "
                              "50 landmarks, cut 40, step (fixed, 1 run): actor 0.60, planner 0.70")
    text = "\n".join(entry.sections)
    row = "| qrl+her-seed3 | 100 landmarks, cut 40, step | fixed | 0.80 | 0.60 | 0.40 | 0.30 | 1.20 |"
    assert row in text


def test_a_comparisons_runs_scored_again_keep_its_headline_and_average_the_draws(tmp_path):
    """``coe-mj evaluate`` files in a comparison's folder (escapes, held-out pairs): a row per file, the
    mean over the escape draws per run and pair set, and the comparison's headline stays."""
    import shutil

    src = ROOT / "results" / "her_large_utd"
    folder = tmp_path / "her_large_utd"
    shutil.copytree(src, folder, ignore=shutil.ignore_patterns("runs", "escapes"))
    plain = site.folder_entry(folder, "q")
    (folder / "escapes").mkdir()

    def file(name: str, success: float, escape: int, draw: int, pairs_seed: int = 1_000_003) -> None:
        cmd = f"coe-mj evaluate --policy results/her_large_utd/runs/coe+her-seed0 --seed {draw}"
        (folder / "escapes" / name).write_text(json.dumps(
            {"env": "PointMaze_Large-v3", "policy": "results/her_large_utd/runs/coe+her-seed0", "kind": "run",
             "episodes": 50, "stall_escape_steps": escape, "stall_escape_action": "held", "pairs": "fixed",
             "pairs_seed": pairs_seed, "eval_success_rate": success,
             "straight_push": {"eval_success_rate": 0.5}, "command": cmd, "git_revision": "abc"}))

    file("a_fixed_draw0.json", 0.9, 40, 0)
    file("a_fixed_draw1.json", 0.8, 40, 1)
    file("a_heldout.json", 0.7, 0, 0, pairs_seed=1_100_003)
    entry = site.folder_entry(folder, "q")
    assert (entry.headline, entry.seeds, entry.env) == (plain.headline, plain.seeds, plain.env)
    text = "\n".join(entry.sections)
    row = "| coe+her-seed0 | fixed | 50 | 40 steps (held) | 1 | 0.80 | — | 0.50 | `a_fixed_draw1.json` |"
    assert row in text
    assert "| coe+her-seed0 | fixed | 40 steps (held) | 2 | 0.85 |" in text
    assert "| coe+her-seed0 | held-out (seed 1,100,003) | none | 1 | 0.70 |" in text


#: an absolute path of a machine: its checkout, temporary, home or scratch folders (an example path in a
#: hand-written page, like ``/shared/sweep``, is not one)
MACHINE_PATH = r"(?<![\w:/.~$-])/(?:work|tmp|home|root|Users|private|var/folders|mnt|scratch)/"


def test_no_page_or_result_names_a_path_of_the_machine_that_made_it():
    import re

    tracked = subprocess.run(["git", "ls-files", "docs", "results", "README.md"], cwd=ROOT,
                             capture_output=True, text=True).stdout.split()
    files = [ROOT / f for f in tracked] or [*ROOT.glob("docs/**/*.md"), *ROOT.glob("results/**/*.json")]
    pattern = re.compile(MACHINE_PATH + "|" + re.escape(str(ROOT)))
    found = []
    for f in files:
        if f.suffix in {".md", ".json", ".toml", ".txt", ".csv", ".jsonl"} and f.is_file():
            found += [f"{f.relative_to(ROOT)}:{n}: {m.group(0)}" for n, line in
                      enumerate(f.read_text().splitlines(), 1) for m in [pattern.search(line)] if m]
    assert not found, "\n".join(found[:20])


def test_results_pages_hold_no_python_literal_in_a_table_cell():
    """Cells are written for people: no ``None``/``nan``/``True``, no list (``[0.98, 1.0]``), no dict; an
    interval ``0.72 [0.71, 0.72]`` is a number with its interval, not a list."""
    import re

    literal = re.compile(r"^\s*\[.*\]\s*$|\bNone\b|\bnan\b|\bTrue\b|\bFalse\b|\{'")
    found = []
    for page in sorted((ROOT / "docs" / "results").glob("*.md")):
        fenced = False
        for n, line in enumerate(page.read_text().splitlines(), 1):
            fenced ^= line.startswith("```")
            if fenced or not line.startswith("|"):
                continue
            cells = [re.sub(r"`[^`]*`", "", c) for c in line.strip().strip("|").split("|")]
            found += [f"{page.name}:{n}: {c.strip()}" for c in cells if literal.search(c)]
    assert not found, "\n".join(found[:20])


def test_a_new_result_made_on_a_dirty_tree_is_refused_and_old_ones_say_dirty(tmp_path):
    from coe_mj.artifacts import dirty_new_results, short_revision

    assert short_revision("0123456789abcdef-dirty") == "0123456-dirty"
    assert short_revision("0123456789abcdef") == "0123456" and short_revision(None) == "—"
    repo = tmp_path / "repo"
    (repo / "results" / "a").mkdir(parents=True)
    (repo / "results" / "a" / "old.json").write_text('{"git_revision": "abc-dirty"}')
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "-C", str(repo), "add", "-A"], check=True)
    subprocess.run([*git, "-C", str(repo), "commit", "-qm", "x"], check=True)
    assert dirty_new_results(repo) == []  # committed: shown as dirty, not refused
    (repo / "results" / "a" / "new.json").write_text('{"git_revision": "def-dirty"}')
    (repo / "results" / "a" / "clean.json").write_text('{"git_revision": "def"}')
    assert dirty_new_results(repo) == ["results/a/new.json"]
    assert dirty_new_results(tmp_path / "not-a-repo") == []


def test_the_index_s_layout_names_committed_folders_and_their_variants():
    """What the pages show first lives in results/index.toml (no folder or variant name in the code): every
    folder it names is committed, and every variant it names is in that folder's report or comparison."""
    res = ROOT / "results"
    for key in ("headline", "headline_table2"):
        for _, rows in site.families(res, key):
            for folder, report, variants in rows:
                (env,) = json.loads((res / folder / report).read_text())["envs"].values()
                assert set(variants) <= set(env["variants"]), (folder, set(variants) - set(env["variants"]))
    for group in tomllib.loads((res / "index.toml").read_text())["headline_figure"]:
        for bar in group["bars"]:
            summary = json.loads((res / bar["folder"] / "her.json").read_text())["summary"]
            assert bar["variant"] in summary, bar
    for c in site.field_comparisons(res):
        assert (res / c["folder"]).is_dir() and (ROOT / "docs" / c["page"]).is_file(), c
        assert c.get("beside") is None or (res / c["beside"] / "her.json").is_file(), c

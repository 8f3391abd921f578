"""The numbers the docs' prose quotes are the committed results' numbers: each table below is rebuilt
from its results file and must appear in the hand-written docs pages as written. (The generated pages,
``docs/results/``, ``docs/reproducing.md``, ``docs/reference/`` and the README's headline tables, are
checked whole by ``tests/test_site.py``.)"""

import json
from pathlib import Path

import pytest
import tomllib

from coe_mj.experiments.report import improvement_by_baseline

ROOT = Path(__file__).resolve().parent.parent
#: the hand-written pages, one text
DOCS = "\n".join(p.read_text() for p in sorted((ROOT / "docs").glob("*.md")))


def results(path: str):
    return json.loads((ROOT / "results" / path).read_text())


def test_env_speed_table():
    for row in results("bench_envs.json")["rows"]:
        mode = "single env" if row["mode"] == "single" else f"batch of {row['batch']:,}"
        if row["mode"] != "single" and "PointMass" in row["env"]:
            mode += " (`mujoco.rollout`)"
        assert f"| `{row['env']}` | {mode} | {row['steps_per_second']:,.0f} |" in DOCS, row["name"]


def test_tabular_speed_table():
    for row in results("bench_tabular.json")["rows"]:
        line = (f"| {row['states']:,} | {row['sweeps_run']} | {row['coe_torch_seconds']:.2f} s | "
                f"{row['coe_naive_numpy_seconds']:.2f} s | {row['bfs_seconds']:.2f} s | "
                f"{row['speedup_vs_naive']:.1f}× |")
        assert line in DOCS, row["board"]


@pytest.mark.parametrize("key, label", [
    ("sb3_ddpg", "stable-baselines3 DDPG (same nets, batch)"),
    ("ddpg", "DDPG (ours, fused Adam, the default)"),
    ("coe_ddpg", "COE-DDPG (paper form, separate grounding step)"), ("ddpg_her", "DDPG+HER (ours)")])
def test_update_speed_table(key, label):
    ups = results("bench_agents.json")["updates_per_second"][key]
    assert f"| {label} | {ups:.1f} |" in DOCS
    ratios = results("bench_agents.json")["ratios"]
    assert f"{ratios['ddpg_vs_sb3']:.2f}× SB3's" in DOCS
    assert f"{ratios['coe_update_cost_vs_ddpg']:.2f}× ours" in DOCS


def test_sweep_throughput():
    d = results("bench_sweep.json")
    seq, sweep = d["rows"]["sequential"]["wall_seconds"], d["rows"]["sweep"]["wall_seconds"]
    assert f"{seq:.1f} s against {sweep:.1f} s, **{d['sweep_vs_sequential']:.2f}×**" in DOCS


def test_table2_fast_values_table():
    d = results("table2_fast_values/table2.json")
    t = d["table"]
    for v, label in (("ddpg", "DDPG"), ("coe-ddpg-consistent", "COE-DDPG (`consistent`)"),
                     ("coe-ddpg-bounded", "COE-DDPG (`bounded`)")):
        per_seed = ", ".join(str(r["solved_epoch"]) if r["solved_epoch"] else "—" for r in d["per_seed"][v])
        assert f"| {label} | {t[v]['mean']:.1f} |" in DOCS
        assert f"| {t[v]['solved_runs']}/{t[v]['runs']} | {per_seed} |" in DOCS


@pytest.mark.parametrize("folder", ["table2_fast_values", "table2_pointmass", "her_umaze",
                                    "her_umaze_insample", "her_medium_insample"])
def test_rliable_report_rows(folder):
    """The reporting table (docs/sweeps.md): each variant's final success IQM [CI] from its report.json."""
    r = results(f"{folder}/report.json")
    (env,) = r["envs"].values()
    for v, d in env["variants"].items():
        m = d["metrics"]["final_success"]
        cell = f"| {d['runs']} | {m['iqm']:.2f} [{m['ci'][0]:.2f}, {m['ci'][1]:.2f}] |"
        rows = [line for line in DOCS.splitlines() if cell in line]
        assert rows, (folder, v, cell)


def test_table2_at_32_seeds():
    d = results("table2_32seeds/table2_32.json")
    assert len(d["per_seed"]["ddpg"]) == 32 and d["complete"]
    for v, label in (("ddpg", "DDPG"), ("coe-ddpg", "COE-DDPG (paper)"),
                     ("coe-ddpg-consistent", "COE-DDPG (`consistent`)")):
        r = d["table"][v]
        assert f"| {label} | {r['mean']:.2f} | {r['min']:g} |" in DOCS
        assert f"| {r['solved_runs']}/{r['runs']} |" in DOCS
    t = d["timing"]
    assert f"**{t['sweep_wall_seconds'] / 60:.1f} min**" in DOCS
    assert f"{t['job_seconds_total'] / 60:.1f} min" in DOCS
    assert f"**{t['speedup_over_one_after_another']:.2f}×**" in DOCS


def test_whole_run_speed_levers_quote_the_committed_bench():
    d = results("bench_runs.json")["runs"]
    ddpg, coe = d["ddpg+her"]["seconds"], d["coe-ddpg-insample-twin-junction+her"]["seconds"]
    sampling = "batch sampling and HER relabelling"
    assert f"{ddpg[sampling]:.1f} s (DDPG+HER) and {coe[sampling]:.1f} s (COE)" in DOCS
    assert f"the fixed-set evaluations {ddpg['evaluation (fixed set)']:.1f} s" in DOCS
    ratios = results("bench_runs.json")["ratios"]
    assert f"**{ratios['ddpg+her_vs_sb3_td3']:.2f}×** TD3+HER's wall time" in DOCS


@pytest.mark.parametrize("folder", ["her_large_planner", "her_umaze_planner", "her_medium_planner"])
def test_the_planner_findings_quote_the_committed_results(folder):
    d = results(f"{folder}/planner.json")["by_variant"]
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe = "coe-ddpg-insample-twin-junction+her"
    for v, label in (("ddpg+her", "DDPG+HER"), (coe, "`insample-twin-junction`")):
        t = d["variants"][v]
        assert (f"| {label} | {t['mean_final_actor']:.2f} {seeds(t['final_actor'])} | "
                f"{t['mean_final_planner']:.2f} {seeds(t['final_planner'])} | "
                f"{t['mean_final_actor_detour']:.2f} | {t['mean_final_planner_detour']:.2f} |") in DOCS


def test_the_400k_planner_findings_quote_the_committed_results():
    poi = results("her_large_planner/planner.json")["by_variant"]["probability_of_improvement"]
    p = poi["coe-ddpg-insample-twin-junction+her/planner over ddpg+her/planner"]
    assert f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}] (rliable" in DOCS


def test_the_demo_budget_table_quotes_the_committed_bench():
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    for b in results("bench_demo.json")["budgets"]:
        assert (f"| {b['updates_per_epoch']:,} | {b['coe_final_mean']:.2f} {seeds(b['coe_final'])} | "
                f"{b['ddpg_final_mean']:.2f} {seeds(b['ddpg_final'])} | {len(b['coe_ahead_on'])}/"
                f"{len(b['seeds'])} | {b['coe_wall_seconds_mean']:.0f} s |") in DOCS


def test_the_tqc_findings_quote_the_committed_comparison():
    """The large maze at 400k with TQC+HER beside our agents (docs/findings.md): per-seed finals, around
    the wall, and the probability that the best COE form and DDPG+HER improve on TQC+HER."""
    d = results("her_large_planner/her.json")["summary"]
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe = "coe-ddpg-insample-twin-junction+her"
    for v, label in (("sb3-tqc+her", "TQC+HER"), ("ddpg+her", "DDPG+HER"), (coe, "`insample-twin-junction`")):
        t = d[v]
        assert (f"| {label} | {len(t['final_success_per_seed'])} | {t['final_success_mean']:.2f} "
                f"{seeds(t['final_success_per_seed'])} | {t['final_detour_success_mean']:.2f} |") in DOCS
    (env,) = results("her_large_planner/her_report.json")["envs"].values()
    poi = env["more_baselines"]["sb3-tqc+her"]
    for v in (coe, "ddpg+her"):
        p = poi[v]["final_success"]
        assert f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}] over TQC+HER" in DOCS


def test_the_stall_escape_findings_quote_the_committed_comparison():
    """Escapes from the stalls in the large maze (docs/findings.md): per-seed finals with and without
    them, around the wall, and the probabilities of improvement from the tagged report."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe = "coe-ddpg-insample-twin-junction+her"
    on = results("her_large_stall_escape/her.json")["summary"]
    off = results("her_large_planner/her.json")["summary"]
    for v, label in (("ddpg+her", "DDPG+HER"), (coe, "`insample-twin-junction`")):
        a, b = on[v], off[v]
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{b['final_success_mean']:.2f} {seeds(b['final_success_per_seed'])} | "
                f"{a['final_detour_success_mean']:.2f} / {b['final_detour_success_mean']:.2f} |") in DOCS
    (env,) = results("her_large_stall_escape/report.json")["envs"].values()
    poi = {"COE": env["more_baselines"][f"{coe}@without"][f"{coe}@escapes"]["final_success"],
           "DDPG+HER": env["probability_of_improvement"]["ddpg+her@escapes"]["final_success"]}
    (within,) = results("her_large_stall_escape/her_report.json")["envs"].values()
    poi["within"] = within["probability_of_improvement"][coe]["final_success"]
    text = " ".join(DOCS.split())
    for p in poi.values():
        assert f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]" in text
    assert (f"is {poi['COE']['p']:.2f} [{poi['COE']['ci'][0]:.2f}, {poi['COE']['ci'][1]:.2f}] for COE and "
            f"{poi['DDPG+HER']['p']:.2f} [{poi['DDPG+HER']['ci'][0]:.2f}, "
            f"{poi['DDPG+HER']['ci'][1]:.2f}] for DDPG+HER") in text


def test_the_actor_penalty_findings_quote_the_committed_runs():
    """The saturated actor in the large maze (docs/findings.md): the penalties' per-seed finals against
    the runs without them, the tagged report's probabilities of improvement, and the audit's
    saturation at the stall points of the runs without."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe = "coe-ddpg-insample-twin-junction+her"
    pre = results("her_large_preact_l2/her.json")["summary"]
    al2 = results("her_large_action_l2/her.json")["summary"]
    off = results("her_large_planner/her.json")["summary"]
    for v, label in (("ddpg+her", "DDPG+HER"), (coe, "`insample-twin-junction`")):
        a, b = pre[v], off[v]
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{seeds(b['final_success_per_seed'][:3])} | {b['final_success_mean']:.2f} |") in DOCS
        a = al2[v]
        n = len(a["final_success_per_seed"])
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{seeds(b['final_success_per_seed'][:n])} |") in DOCS
    (env,) = results("her_large_preact_l2/report.json")["envs"].values()
    text = " ".join(DOCS.split())
    fmt = lambda p: f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"  # noqa: E731
    assert fmt(env["probability_of_improvement"]["ddpg+her@preact"]["final_success"]) in text
    assert fmt(env["more_baselines"][f"{coe}@without"][f"{coe}@preact"]["final_success"]) in text
    audit = {r["variant"]: [] for r in results("her_large_planner/policy_audit.json")["results"]}
    for r in results("her_large_planner/policy_audit.json")["results"]:
        audit[r["variant"]].append(next(s for s in r["stalls"] if s["group"] == "all"))
    sat = {v: sum(s["saturated"] for s in rows) / len(rows) for v, rows in audit.items()}
    assert (f"beyond 3 in some axis at {sat[coe]:.2f} (COE) and {sat['ddpg+her']:.2f} (DDPG+HER) of the "
            f"stall points") in text


def test_the_umaze_actor_penalty_check_quotes_the_committed_runs():
    """The U-maze no-regression check of ``preact_l2`` (docs/findings.md): per-seed finals and env
    steps to 90% with and without it, and the probability of reaching 90% sooner."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    steps = lambda xs: "[" + ", ".join(f"{x // 1000}k" for x in xs) + "]"  # noqa: E731
    rows = (("her_umaze_preact_l2", "with `preact_l2=0.001`"), ("her_umaze_planner", "without"))
    for folder, label in rows:
        s = results(f"{folder}/her.json")["summary"]["ddpg+her"]
        assert (f"| {label} | {s['final_success_mean']:.2f} {seeds(s['final_success_per_seed'])} | "
                f"{steps(s['steps_to_90'])} |") in DOCS
    (env,) = results("her_umaze_preact_l2/report.json")["envs"].values()
    p = env["probability_of_improvement"]["ddpg+her@preact"]["env_steps_to_90"]
    assert f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]" in " ".join(DOCS.split())



def test_the_whole_run_buffer_findings_quote_the_committed_runs():
    """A buffer that holds the whole run (docs/findings.md): the large maze's per-seed finals and
    failures against the runs without it, the probabilities of improvement, what the critics know at
    the stall points, what the buffers hold, and the U-maze no-regression rows."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    steps = lambda xs: "[" + ", ".join(f"{x // 1000}k" for x in xs) + "]"  # noqa: E731
    fmt = lambda p: f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"  # noqa: E731
    coe, ddpg = "coe-ddpg-insample-twin-junction+her", "ddpg+her"
    labels = ((ddpg, "DDPG+HER"), (coe, "`insample-twin-junction`"))
    text = " ".join(DOCS.split())

    def audit(folder):
        out = {}
        for r in results(f"{folder}/policy_audit.json")["results"]:
            end = next(e for e in r["episode_ends"] if e["group"] == "all")
            stall = next(s for s in r["stalls"] if s["group"] == "all")
            out.setdefault(r["variant"], []).append((end["failures"], stall["critic_knows_way"],
                                                     stall["chance_knows_way"], end["stalled_fraction"],
                                                     stall["saturated"]))
        return {v: [sum(col) / len(col) for col in zip(*rows, strict=True)] for v, rows in out.items()}

    on = results("her_large_replay/her.json")["summary"]
    off = results("her_large_planner/her.json")["summary"]
    a_on, a_off = audit("her_large_replay"), audit("her_large_planner")
    for v, label in labels:
        a, b = on[v], off[v]
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{b['final_success_mean']:.2f} {seeds(b['final_success_per_seed'])} | "
                f"{a['final_detour_success_mean']:.2f} / {b['final_detour_success_mean']:.2f} | "
                f"{a_on[v][0]:.1f} / {a_off[v][0]:.1f} |") in DOCS
    two = lambda d, k: f"{d[ddpg][k]:.2f} and {d[coe][k]:.2f}"  # noqa: E731
    assert (f"good on {two(a_on, 1)} of them against {two(a_on, 2)} by chance (without: {two(a_off, 1)} "
            f"against {two(a_off, 2)})") in text
    assert f"stalled ({two(a_on, 3)} of them, against {two(a_off, 3)})" in text
    assert f"saturated at {two(a_on, 4)} of the stall points" in text
    means = [f"{d[v]['mean_over_evals']:.2f}" for v in (coe, ddpg) for d in (on, off)]
    assert "mean success is {} against {} (COE) and {} against {}".format(*means) in text
    (env,) = results("her_large_replay/report.json")["envs"].values()
    (within,) = results("her_large_replay/her_report.json")["envs"].values()
    vs_coe = env["more_baselines"][f"{coe}@without"]
    assert f"improvement {fmt(env['probability_of_improvement'][f'{ddpg}@replay']['final_success'])}" in text
    assert f"is {fmt(vs_coe[f'{coe}@replay']['final_success'])}, an interval" in text
    assert f"over it: {fmt(vs_coe[f'{ddpg}@replay']['final_success'])}" in text
    assert f"{fmt(within['probability_of_improvement'][coe]['final_success'])} on the final success" in text
    assert f"steps; {fmt(within['probability_of_improvement'][coe]['env_steps_to_50'])})" in text
    cov = {(r["run"], r["capacity"]): r
           for r in results("her_large_replay/replay_coverage.json")["runs"]}
    assert len(cov) == 20
    mean = lambda xs: sum(xs) / len(xs)  # noqa: E731

    def buf(variant, capacity, part, key):
        return mean([r[part][key] for (run, c), r in cov.items()
                     if run.startswith(variant) and c == capacity])

    def three(v, key):  # whole buffer, its newest 50,000 rows, the small buffers of the runs without
        return [buf(v, 400_000, "all", key), buf(v, 400_000, "newest_50000", key), buf(v, 50_000, "all", key)]

    eff = {v: three(v, "effective_squares") for v in (ddpg, coe)}
    assert ("{:.0f} equally visited squares would hold DDPG+HER's rows with the same entropy, against {:.0f} "
            "for the same buffer's newest 50,000 rows and {:.0f} for").format(*eff[ddpg]) in text
    assert "(COE: {:.0f}, {:.0f} and {:.0f})".format(*eff[coe]) in text
    pair = {v: three(v, "pair_steps_mean") for v in (ddpg, coe)}
    assert ("distance is {:.1f} steps over the whole buffer against {:.1f} over its newest rows (COE: {:.1f} "
            "against {:.1f}), and {:.1f} (COE {:.1f}) in the small").format(
        *pair[ddpg][:2], *pair[coe][:2], pair[ddpg][2], pair[coe][2]) in text
    def planner(folder, v):  # 100 landmarks, 50 landmarks, the actor alone
        d = results(f"{folder}/settings/settings.json")["variants"][v]
        return d["settings"]["100:40:step"]["mean"], d["settings"]["50:40:step"]["mean"], d["actor_mean"]

    assert ("COE's planner scores {:.2f} (100 landmarks, cut at 40) and {:.2f} (50) against its actor's "
            "{:.2f}").format(*planner("her_large_replay", coe)) in text
    assert "DDPG+HER's {:.2f} and {:.2f} against {:.2f}".format(*planner("her_large_replay", ddpg)) in text
    assert ("small buffer: COE {:.2f} and {:.2f} against {:.2f}, DDPG+HER {:.2f} and {:.2f} against "
            "{:.2f})").format(*planner("her_large_planner", coe), *planner("her_large_planner", ddpg)) in text
    on = results("her_umaze_replay/her.json")["summary"]
    off = results("her_umaze_planner/her.json")["summary"]
    for v, label in labels:
        a, b = on[v], off[v]
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{b['final_success_mean']:.2f} {seeds(b['final_success_per_seed'])} | "
                f"{steps(a['steps_to_90'])} | {steps(b['steps_to_90'])} |") in DOCS
    (env,) = results("her_umaze_replay/report.json")["envs"].values()
    vs_coe = env["more_baselines"][f"{coe}@without"]
    assert f"switch {fmt(vs_coe[f'{coe}@replay']['final_success'])})" in text
    poi = env["probability_of_improvement"][f"{ddpg}@replay"]["final_success"]
    assert f"of {fmt(poi)}: an interval" in text
    low = lambda xs: f"{min(xs):.2f}–{max(xs):.2f}"  # noqa: E731
    assert f"is {low(on[ddpg]['min_after_90'])}, against {low(off[ddpg]['min_after_90'])} without" in text


def test_the_act_time_escape_findings_quote_the_committed_scores():
    """Stall escapes at act time (docs/findings.md): the table of the Large runs with and without
    escapes on the fixed and held-out sets, the straight push, the between-agents probabilities, the
    failing-pairs counts and how the episodes end."""
    fmt = lambda p: f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"  # noqa: E731
    coe, ddpg = "coe-ddpg-insample-twin-junction+her", "ddpg+her"
    text = " ".join(DOCS.split())
    d = results("her_large_replay/escape_eval.json")
    fixed, held = d["summary"]["fixed"], d["summary"]["held_out"]
    assert d["steps"] == 40 and d["draws"] == 3 and d["held_out_episodes"] == 100
    for folder, buffer in (("her_large_replay", "whole run"), ("her_large_planner", "50,000")):
        for v, label in ((coe, "`insample-twin-junction`"), (ddpg, "DDPG+HER")):
            a, b = fixed[f"{folder}/{v}"], held[f"{folder}/{v}"]
            per = lambda s: f"{s['with_mean']:.2f} [" + ", ".join(f"{x:.2f}" for x in s["with_per_run"]) + "]"  # noqa: E731
            assert (f"| {label} | {buffer} | {a['without_mean']:.2f} | {per(a)} | {b['without_mean']:.2f} | "
                    f"{per(b)} |") in DOCS
        between = [fixed, held]
        assert all(s[f"{folder}/{coe}"]["with_over"][f"{folder}/{ddpg}"]["p"] >= 0.9 for s in between)
    runs = d["runs"].values()
    straight = [(sum(r[k]["straight_without"] for r in runs) / len(runs),
                 sum(sum(r[k]["straight_with"]) / len(r[k]["straight_with"]) for r in runs) / len(runs))
                for k in ("fixed", "held_out")]
    assert "| the straight push | — | {:.2f} | {:.2f} | {:.2f} | {:.2f} |".format(*straight[0],
                                                                            *straight[1]) in DOCS
    p = [s[g]["with_over_without"]["p"] for s in (fixed, held) for g in s]
    assert f"is {min(p):.2f}–{max(p):.2f} in every group and set" in text
    replay = f"her_large_replay/{coe}", f"her_large_replay/{ddpg}"
    assert (f"{fmt(fixed[replay[0]]['with_over'][replay[1]])} on the fixed set and "
            f"{fmt(held[replay[0]]['with_over'][replay[1]])} on the held-out pairs") in text
    groups = results("her_large_replay/failing_pairs.json")["groups"]
    g = groups[replay[0]]
    assert (f"COE's five whole-run seeds all solve {g['solved_by_every_seed']['pairs']}, none solves "
            f"{g['solved_by_no_seed']['pairs']}") in text
    assert f"and {g['solved_by_some']['pairs']} are solved by some seeds" in text
    failed_somewhere = g["solved_by_some"]["pairs"] + g["solved_by_no_seed"]["pairs"]
    assert (f"of the {failed_somewhere} pairs that some COE seed fails, another seed solves "
            f"{g['solved_by_some']['pairs']}") in text
    eps = results("her_large_replay/escape_episodes.json")["runs"]
    ends = [r["with"]["failures_stalled_at_end"] for r in eps.values()]

    from coe_mj.experiments.sweep import folder_variant

    def by_group(key, part):
        out = {}
        for run, r in eps.items():
            out.setdefault(folder_variant(Path(run)), []).append(r[part][key])
        return [sum(x) / len(x) for x in out.values()]

    stalled = by_group("failures_stalled_at_end", "with")
    before = by_group("failures_stalled_at_end", "without")
    per_fail = by_group("escapes_per_failure", "with")
    assert len(ends) == 20
    assert (f"{min(stalled):.2f}–{max(stalled):.2f} of the failing episodes end stalled, against "
            f"{min(before):.2f}–{max(before):.2f} without") in text
    assert f"begins {min(per_fail):.1f}–{max(per_fail):.1f} escapes" in text


def test_the_medium_whole_run_buffer_and_escape_findings_quote_the_committed_runs():
    """The medium maze with a buffer that holds the whole run, and act-time escapes in Medium and the
    U-maze (docs/findings.md), against the committed summaries."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    fmt = lambda p: f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"  # noqa: E731
    low = lambda xs: f"{min(xs):.2f}–{max(xs):.2f}"  # noqa: E731
    coe, ddpg = "coe-ddpg-insample-twin-junction+her", "ddpg+her"
    text = " ".join(DOCS.split())
    on = results("her_medium_replay/her.json")["summary"]
    off = results("her_medium_planner/her.json")["summary"]
    for v, label in ((ddpg, "DDPG+HER"), (coe, "`insample-twin-junction`")):
        a, b = on[v], off[v]
        assert (f"| {label} | {a['final_success_mean']:.2f} {seeds(a['final_success_per_seed'])} | "
                f"{b['final_success_mean']:.2f} {seeds(b['final_success_per_seed'])} | "
                f"{a['final_detour_success_mean']:.2f} / {b['final_detour_success_mean']:.2f} | "
                f"{low(a['min_after_90'])} |") in DOCS
    assert on[coe]["final_success_mean"] >= 0.95 and f"{on[coe]['final_success_mean']:.3f}, is over" in text
    assert sum(x < 0.85 for x in on[coe]["min_after_90"]) == 4  # "below the 0.85 on four seeds"
    (env,) = results("her_medium_replay/report.json")["envs"].values()
    ddpg_gain = env["probability_of_improvement"][f"{ddpg}@replay"]["final_success"]
    coe_gain = env["more_baselines"][f"{coe}@without"][f"{coe}@replay"]["final_success"]
    assert f"(probability of improvement {fmt(ddpg_gain)})" in text
    assert f"({fmt(coe_gain)}, an interval" in text
    (within,) = results("her_medium_replay/her_report.json")["envs"].values()
    w = within["probability_of_improvement"][coe]
    assert f"(probability of improvement {fmt(w['env_steps_to_90'])}); that it ends" in text
    assert f"probability of {fmt(w['final_success'])}, no evidence" in text
    for folder in ("her_medium_replay", "her_umaze_replay"):
        d = results(f"{folder}/escape_eval.json")
        assert d["steps"] == 40 and d["draws"] == 3 and len(d["runs"]) == 20
    m = results("her_medium_replay/escape_eval.json")["summary"]
    arrow = lambda s: f"{s['without_mean']:.2f} → {s['with_mean']:.2f}"  # noqa: E731
    assert (f"COE goes {arrow(m['fixed'][f'her_medium_replay/{coe}'])} on the fixed set and "
            f"{arrow(m['held_out'][f'her_medium_replay/{coe}'])} on the held-out pairs") in text
    assert f"with the paper's buffer COE {arrow(m['fixed'][f'her_medium_planner/{coe}'])}" in text
    u = results("her_umaze_replay/escape_eval.json")["summary"]
    ends = [s["with_mean"] for k in u for s in u[k].values()]
    assert f"every group ends at {low(ends)} with escapes on both sets" in text


def test_the_medium_escape_at_every_evaluation_findings_quote_the_committed_runs():
    """Escapes at every evaluation in the medium maze (docs/findings.md): the plain curves are
    her_medium_replay's, point for point; the table's finals, steps to 90% and lowest values with and
    without escapes; the counts after 150k."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe = "coe-ddpg-insample-twin-junction+her"
    d = results("her_medium_escape_eval/her.json")
    assert d["curves"][coe] == results("her_medium_replay/her.json")["curves"][coe]
    s = d["summary"][coe]
    curves = d["curves"][coe]
    escapes = [r["escape_curve"] for r in d["runs"][coe]]
    firsts = [next(i for i, (_, x) in enumerate(c) if x >= 0.9) for c in curves]
    from_plain = [min(x for _, x in e[i:]) for e, i in zip(escapes, firsts, strict=True)]
    assert (f"| actor alone | {s['final_success_mean']:.2f} {seeds(s['final_success_per_seed'])} | "
            f"[{', '.join(map(str, s['steps_to_90']))}] | {seeds(s['min_after_90'])} | — |") in DOCS
    steps = ", ".join(map(str, s["escape_steps_to_90"]))
    assert (f"| with stall escapes | {s['escape_final_success_mean']:.2f} "
            f"{seeds(s['escape_final_success_per_seed'])} | [{steps}] | "
            f"{seeds(s['escape_min_after_90'])} | {seeds(from_plain)} |") in DOCS
    passing = sum(x >= 0.85 for x in s["escape_min_after_90"])
    assert passing == 3 and sum(x >= 0.85 for x in s["min_after_90"]) == 1
    assert min(from_plain) >= 0.86
    late = [x for c in curves for st, x in c if st > 150_000]
    late_escaped = [x for e in escapes for st, x in e if st > 150_000]
    assert sum(x < 0.85 for x in late) == 9 and min(late) == 0.74 and min(late_escaped) == 0.88


def test_the_large_escape_at_every_evaluation_and_ways_findings_quote_the_committed_scores():
    """Escapes at every evaluation in the large maze and the ways out of a stall (docs/findings.md):
    the plain curves are her_large_replay's seeds 0 and 1; the escape table and both ways tables are the
    committed summaries; the escape counts quoted for COE seed 0."""
    seeds = lambda xs: "[" + ", ".join(f"{x:.2f}" for x in xs) + "]"  # noqa: E731
    coe, ddpg = "coe-ddpg-insample-twin-junction+her", "ddpg+her"
    d, ref = results("her_large_escape_eval/her.json"), results("her_large_replay/her.json")
    for v, label in ((coe, "`insample-twin-junction`"), (ddpg, "DDPG+HER")):
        assert d["curves"][v] == ref["curves"][v][:2]
        s, runs, curves = d["summary"][v], d["runs"][v], d["curves"][v]
        high = [max(x for _, x in r["escape_curve"]) for r in runs]
        alone = sum(sum(x for _, x in c[-10:]) / 10 for c in curves) / len(curves)
        escaped = sum(sum(x for _, x in r["escape_curve"][-10:]) / 10 for r in runs) / len(runs)
        assert (f"| {label} | {s['final_success_mean']:.2f} {seeds(s['final_success_per_seed'])} | "
                f"{s['escape_final_success_mean']:.2f} {seeds(s['escape_final_success_per_seed'])} | "
                f"{seeds(high)} | {alone:.2f} → {escaped:.2f} |") in DOCS
    at_90 = [sum(x >= 0.9 for _, x in r["escape_curve"]) for v in (coe, ddpg) for r in d["runs"][v]]
    assert at_90 == [1, 0, 0, 0]
    labels = {"without": "actor alone", "random": "random heading (as committed)",
              "across": "push turned a quarter turn (`across`)",
              "one": "waypoint, one hop of the composition",
              "graph": "waypoint, landmark graph", "after": "planner from the first stall on",
              "planner": "planner, no escapes", "planner+random": "planner with random headings"}
    cell = lambda s, k: f"{s[k + '_mean']:.2f} {seeds(s[k + '_per_run'])}"  # noqa: E731
    for name, n in (("validation", 50), ("heldout", 100)):
        w = results(f"her_large_escape_eval/escape_ways_{name}.json")
        assert w["episodes"] == n and w["draws"] == 3 and len(w["runs"]) == 4
        s = w["summary"]
        for k in ("without", *w["ways"]):
            c, b = s[f"her_large_escape_eval/{coe}"], s[f"her_large_escape_eval/{ddpg}"]
            assert f"| {labels[k]} | {cell(c, k)} | {cell(b, k)} |" in DOCS, (name, k)
    one = results("her_large_escape_eval/escape_ways/escape_ways_validation_coe.json")["runs"]
    (r,) = one.values()
    per = {k: [x["escapes_per_episode"] for x in r[k]["draws"]] for k in ("random", "across", "one", "graph")}
    assert 1.5 <= min(per["random"]) and max(per["random"]) <= 1.6
    assert 1.15 <= min(per["across"]) and max(per["across"]) <= 1.3
    assert 1.55 <= min(per["one"] + per["graph"]) and max(per["one"] + per["graph"]) <= 2.5


def field_value_rows(folder: str) -> list[dict]:
    """The value-truth rows of a field comparison, read from the files results/index.toml lists for its
    page (the ones the generated table pools), in that order."""
    index = tomllib.loads((ROOT / "results" / "index.toml").read_text())
    files = next(f["values"] for f in index["field"] if f["folder"] == folder)
    return [r for f in files for r in json.loads((ROOT / "results" / folder / f).read_text())]


def test_the_field_agents_findings_quote_the_committed_comparison():
    """The lab notes' section on the field's agents in the U-maze, claim by claim, against
    results/her_umaze_field (her.json, its rliable report, the value truth) and the update bench."""
    res = ROOT / "results"
    d = json.loads((res / "her_umaze_field" / "her.json").read_text())
    s = d["summary"]
    text = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "## The field's composition-aware agents in the U-maze" in text
    assert s["ddpg+her"]["final_success_per_seed"] == [1.0] * 5
    five = ("ddpg+her", "coe-ddpg-insample-twin-junction+her", "crl+her", "ddpg-mrn+her",
            "coe-ddpg-insample-twin-junction-mrn+her")
    assert [s[v]["final_success_per_seed"][3:] for v in five] == \
        [[1.0, 1.0], [1.0, 1.0], [0.92, 0.86], [0.86, 0.98], [0.78, 0.76]]  # seed 3 as the lost runs ended
    assert s["trl+her"]["final_success_per_seed"][3:] == [0.98, 1.0]
    assert f"{s['coe-ddpg-insample-twin-junction+her']['final_success_mean']:.2f}" == "0.98"
    assert f"{s['trl+her']['final_success_mean']:.2f}" == "0.97"
    coe90, ddpg90 = (s[v]["steps_to_90"] for v in ("coe-ddpg-insample-twin-junction+her", "ddpg+her"))
    assert all(c < b for c, b in zip(coe90, ddpg90, strict=True))
    assert (min(coe90), max(coe90), min(ddpg90), max(ddpg90)) == (24_000, 42_000, 48_000, 60_000)
    crl = s["crl+her"]  # three seeds push straight, the other two go around the wall on part of the set
    assert crl["final_success_per_seed"] == [0.84, 0.84, 0.84, 0.92, 0.86]
    assert d["straight_line_success"] == 0.86
    around = crl["detour_set_last3_per_seed"]
    assert max(around[:3]) <= 0.02 and [round(x, 2) for x in around[3:]] == [0.55, 0.32]
    assert crl["steps_to_90"] == [None, None, None, 18_000, None]
    qrl = s["qrl+her"]  # five seeds: just below DDPG+HER on the final, sooner to 90%
    assert qrl["final_success_per_seed"] == [1.0, 0.92, 0.94, 0.88, 0.92]
    assert f"{qrl['final_success_mean']:.2f}" == "0.93" and round(qrl["final_last3_per_seed"][4], 2) == 0.91
    assert qrl["steps_to_90"] == [12_000, 48_000, 12_000, 18_000, 54_000]
    assert [round(x, 2) for x in qrl["detour_set_last3_per_seed"]] == [0.96, 0.87, 0.85, 0.38, 0.72]
    assert [round(s[v]["detour_set_last3_mean"], 2) for v in ("qrl+her", "trl+her")] == [0.76, 0.86]
    assert "**It ends at 0.92** (the last three evaluations 0.91)" in text
    assert s["ddpg-mrn-plain+her"]["final_success_mean"] < 0.3
    mrn, coe_mrn = s["ddpg-mrn+her"], s["coe-ddpg-insample-twin-junction-mrn+her"]
    assert 0.4 < mrn["detour_set_last3_mean"] < 0.6 < mrn["final_success_mean"]
    coe = s["coe-ddpg-insample-twin-junction+her"]
    assert coe_mrn["final_success_mean"] < min(coe["final_success_mean"], mrn["final_success_mean"])
    assert coe_mrn["detour_set_last3_mean"] < min(coe["detour_set_last3_mean"], mrn["detour_set_last3_mean"])
    env = json.loads((res / "her_umaze_field" / "her_report.json").read_text())["envs"]["PointMaze_UMaze-v3"]
    coe_name = "coe-ddpg-insample-twin-junction+her"
    over = improvement_by_baseline(env)
    p_over = {b: p[coe_name] for b, p in over.items()}
    assert p_over["ddpg+her"]["env_steps_to_90"]["p"] == 1.0
    lo, hi = p_over["trl+her"]["final_success"]["ci"]
    assert lo < 0.5 < hi
    assert p_over["ddpg-mrn+her"]["final_success"]["ci"][0] > 0.5
    assert p_over["crl+her"]["final_success"]["ci"][0] > 0.5
    lo, hi = p_over["trl+her"]["env_steps_to_90"]["ci"]  # above 0.5 at four seeds, not at five
    assert lo < 0.5 < hi
    assert over["ddpg+her"]["qrl+her"]["env_steps_to_90"] == {"p": 0.9, "ci": [0.64, 1.0]}
    assert over["qrl+her"]["ddpg+her"]["final_success"] == {"p": 0.9, "ci": [0.7, 1.0]}  # DDPG+HER ahead
    assert over["qrl+her"][coe_name]["final_success"] == {"p": 0.8, "ci": [0.5, 1.0]}
    assert over["qrl+her"][coe_name]["env_steps_to_90"] == {"p": 0.4, "ci": [0.0, 0.8]}
    rows = field_value_rows("her_umaze_field")
    far = {}
    for r in rows:
        if r["distance_low"] == 45:
            far.setdefault(r["group"], []).append(r["mean_abs_error_steps"])
    far = {g: sum(v) / len(v) for g, v in far.items()}  # the pooled means of the generated table
    order = sorted(["ddpg+her", "qrl+her", "coe-ddpg-insample-twin-junction+her", "trl+her"], key=far.get)
    assert order == ["ddpg+her", "qrl+her", "coe-ddpg-insample-twin-junction+her", "trl+her"]
    assert [round(far[v]) for v in ("ddpg+her", "qrl+her", "coe-ddpg-insample-twin-junction+her", "trl+her",
                                    "crl+her", "ddpg-mrn+her")] == [26, 38, 40, 62, 41, 78]
    assert all(r["mean_error_steps"] < 0 for r in rows if r["group"] == "crl+her")
    ratios = json.loads((res / "bench_field_agents.json").read_text())["ratios"]
    assert round(ratios["qrl_vs_ddpg"]) == 10
    assert round(ratios["coe-ddpg-insample-twin-junction-mrn_vs_ddpg"]) == 5
    assert "Three of its five seeds end at 0.84" in text


def test_the_contributing_map_names_every_module():
    """docs/contributing.md's map of the code names every module of the packages (by its name in
    backticks, alone or in a path), so a new module is placed on the map when it is added."""
    import re

    root = Path(__file__).resolve().parent.parent
    named = set()
    for name in re.findall(r"`([\w./:]+)`", (root / "docs" / "contributing.md").read_text()):
        named |= set(re.split(r"[./:]", name))
    missing = [str(p.relative_to(root)) for d in ("coe_mj", "agents", "envs", "coe_base")
               for p in sorted((root / d).rglob("*.py")) if p.name != "__init__.py" and p.stem not in named]
    assert not missing, f"docs/contributing.md does not name: {missing}"


def test_the_large_field_findings_quote_the_committed_comparison():
    """The lab notes' section on the field's agents in the large maze against results/her_large_field, the
    committed her_large_replay runs beside it, the oracle and FetchReach's field comparison."""
    res = ROOT / "results"
    s = json.loads((res / "her_large_field" / "her.json").read_text())["summary"]
    text = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "## The field's composition-aware agents in the large maze" in text
    q = s["qrl+her"]
    assert q["final_success_per_seed"] == [0.8, 0.6, 0.68, 0.68, 0.72]
    assert f"{q['final_success_mean']:.2f}" == "0.70"
    assert [round(x, 2) for x in q["final_last3_per_seed"]] == [0.81, 0.6, 0.67, 0.67, 0.73]
    assert [round(x, 2) for x in q["detour_set_last3_per_seed"]] == [0.67, 0.43, 0.54, 0.55, 0.57]
    assert round(q["detour_set_last3_mean"], 2) == 0.55
    assert "**The third seed ends at 0.68**" in text and "**They end at 0.68 and 0.72**" in text
    values = field_value_rows("her_large_field")
    qrl_far = [r["mean_abs_error_steps"] for r in values
               if r["group"] == "qrl+her" and r["distance_low"] == 160]
    assert len(qrl_far) == 5 and round(sum(qrl_far) / 5) == 42 and [round(x) for x in qrl_far[3:]] == [31, 57]
    assert [[round(x, 2) for x in s[v]["detour_set_last3_per_seed"]] for v in ("trl+her", "ddpg-mrn+her",
                                                                             "crl+her")] == \
        [[0.35, 0.28, 0.29, 0.27, 0.24], [0.2, 0.19, 0.16, 0.09, 0.29], [0.06, 0.13, 0.2, 0.29, 0.12]]
    assert [s[v]["final_success_per_seed"] for v in ("trl+her", "ddpg-mrn+her", "crl+her")] == \
        [[0.56, 0.5, 0.54, 0.4, 0.32], [0.6, 0.56, 0.48, 0.54, 0.58], [0.52, 0.56, 0.52, 0.64, 0.46]]
    assert [f"{s[v]['final_success_mean']:.2f}" for v in ("trl+her", "ddpg-mrn+her", "crl+her")] == \
        ["0.46", "0.55", "0.54"]
    assert round(s["trl+her"]["final_last3_per_seed"][2], 2) == 0.45
    far = [r["mean_abs_error_steps"] for r in values if r["group"] == "trl+her" and r["distance_low"] == 160]
    assert [round(x, 1) for x in far] == [847.5, 614.7, 157.8, 276.1, 359.6] and round(sum(far) / 5) == 451
    assert "**The third seed lands where the first two did.** It ends at 0.54" in text
    mrn = s["coe-ddpg-insample-twin-junction-mrn+her"]  # COE on the MRN critic (item 4)
    assert mrn["final_success_per_seed"] == [0.34, 0.38, 0.0, 0.14, 0.04]
    assert round(mrn["detour_set_last3_mean"], 2) == 0.09 and f"{mrn['final_success_mean']:.2f}" == "0.18"
    assert "COE on the MRN critic's five seeds end at 0.34, 0.38, 0.00, 0.14 and 0.04" in text
    assert "**The new seeds end where the first ones did, or lower.**" in text
    vs = json.loads((res / "her_large_field" / "vs_coe" / "report.json").read_text())["envs"]
    pi = vs["PointMaze_Large-v3"]
    over = improvement_by_baseline(pi)
    coe = "coe-ddpg-insample-twin-junction+her@replay"
    for base in ("trl+her@field", "crl+her@field", "ddpg-mrn+her@field"):  # every COE run above theirs
        assert over[base][coe]["final_success"] == {"p": 1.0, "ci": [1.0, 1.0]}, base
    assert pi["baseline"] == "qrl+her@field"  # QRL's five seeds straddle COE's five: level
    assert over["qrl+her@field"][coe]["final_success"] == {"p": 0.68, "ci": [0.3, 1.0]}
    assert over["ddpg+her@replay"]["qrl+her@field"]["final_success"] == {"p": 0.78, "ci": [0.42, 1.0]}
    ddpg = "ddpg+her@replay"  # at five seeds only TRL is clearly below DDPG+HER
    assert over["trl+her@field"][ddpg]["final_success"] == {"p": 0.94, "ci": [0.76, 1.0]}
    for base in ("crl+her@field", "ddpg-mrn+her@field"):
        lo, hi = over[base][ddpg]["final_success"]["ci"]
        assert lo < 0.5 < hi, base
    assert all(x is None for r in s.values() for x in r["steps_to_90"])
    replay = json.loads((res / "her_large_replay" / "her.json").read_text())["summary"]
    coe = replay["coe-ddpg-insample-twin-junction+her"]["final_success_per_seed"]
    assert 0.6 < min(coe) == 0.7 and max(coe) == 0.72 < 0.8
    assert round(replay["ddpg+her"]["final_success_mean"], 2) == 0.62
    oracle = json.loads((res / "oracle" / "PointMaze_Large-v3_fixed.json").read_text())
    assert oracle["eval_success_rate"] == 1.0 and oracle["straight_push"]["eval_success_rate"] == 0.52
    fetch = json.loads((res / "her_fetchreach_field" / "her.json").read_text())["summary"]
    assert all(fetch[v]["final_success_per_seed"] == [1.0] * 5
               for v in ("ddpg+her", "trl+her", "crl+her", "ddpg-mrn+her"))
    assert fetch["qrl+her"]["final_success_per_seed"] == [0.54, 1.0, 0.66, 0.8, 1.0]
    assert sum(x is not None for x in fetch["qrl+her"]["steps_to_90"]) == 2
    # COE's best form and COE on the MRN critic, added later: every seed at 1.00, as the lab notes say
    coe, mrn = (fetch[f"coe-ddpg-insample-twin-junction{x}+her"] for x in ("", "-mrn"))
    assert coe["final_success_per_seed"] == mrn["final_success_per_seed"] == [1.0] * 5
    spans = [f"{min(r['steps_to_90']) // 1000}k–{max(r['steps_to_90']) // 1000}k"
             for r in (coe, fetch["ddpg+her"], mrn)]
    assert spans == ["2k–4k", "3k–9k", "4k–6k"]
    assert [round(r["wall_seconds_mean"] / 60, 1) for r in (coe, mrn)] == [1.5, 3.0]
    notes = (ROOT / "docs" / "lab-notes.md").read_text().replace("\n", " ")
    assert "COE's best form reaches 90% at 2k–4k env steps (DDPG+HER 3k–9k) in 1.5 minutes a run; " \
        "on the MRN critic it reaches 90% at 4k–6k in 3.0 minutes" in notes


def test_the_medium_field_notes_quote_the_committed_comparison():
    """The lab notes' section on the field's agents in the medium maze (three seeds each) against
    results/her_medium_field, its rliable report beside COE's and DDPG+HER's runs, and the
    her_medium_replay references."""
    res = ROOT / "results"
    d = json.loads((res / "her_medium_field" / "her.json").read_text())
    s = d["summary"]
    assert d["missing_runs"] == []
    q = s["qrl+her"]  # QRL's three seeds: below COE and DDPG+HER, the best around the wall
    assert q["final_success_per_seed"] == [0.82, 0.76, 0.82] and q["steps_to_90"] == [None, 54_000, None]
    assert [round(x, 2) for x in q["final_last3_per_seed"]] == [0.77, 0.75, 0.79]
    assert [round(x, 2) for x in q["detour_set_last3_per_seed"]] == [0.72, 0.71, 0.66]
    assert [f"{s[v]['detour_set_last3_mean']:.2f}" for v in ("qrl+her", "trl+her")] == ["0.70", "0.60"]
    assert [f"{s[v]['final_success_mean']:.2f}" for v in ("qrl+her", "trl+her")] == ["0.80", "0.77"]
    far = [r["mean_abs_error_steps"] for r in field_value_rows("her_medium_field")
           if r["group"] == "qrl+her" and r["distance_low"] == 75]
    assert [round(x) for x in far] == [39, 39, 40]
    assert [s[v]["final_success_per_seed"] for v in ("trl+her", "crl+her", "ddpg-mrn+her")] == \
        [[0.82, 0.74, 0.74], [0.74, 0.68, 0.64], [0.66, 0.66, 0.68]]
    assert s["trl+her"]["steps_to_90"] == [240_000, None, None]
    assert all(x is None for v in ("crl+her", "ddpg-mrn+her") for x in s[v]["steps_to_90"])
    assert [[round(x, 2) for x in s[v]["detour_set_last3_per_seed"]]
            for v in ("trl+her", "crl+her", "ddpg-mrn+her")] == \
        [[0.48, 0.74, 0.59], [0.35, 0.17, 0.13], [0.17, 0.31, 0.12]]
    ref = json.loads((res / "her_medium_replay" / "her.json").read_text())["summary"]
    assert [round(ref[v]["final_success_mean"], 2) for v in ("coe-ddpg-insample-twin-junction+her",
                                                               "ddpg+her")] == [0.96, 0.91]
    pi = json.loads((res / "her_medium_field" / "vs_coe" / "report.json").read_text())["envs"][
        "PointMaze_Medium-v3"]
    over = improvement_by_baseline(pi)
    # every COE run ends above every run of the field's agents
    for base in ("qrl+her@field", "trl+her@field", "crl+her@field", "ddpg-mrn+her@field"):
        assert over[base]["coe-ddpg-insample-twin-junction+her@replay"]["final_success"] == \
            {"p": 1.0, "ci": [1.0, 1.0]}, base
    assert over["qrl+her@field"]["ddpg+her@replay"]["final_success"] == {"p": 1.0, "ci": [1.0, 1.0]}
    qrl_over_trl = over["trl+her@field"]["qrl+her@field"]["final_success"]
    assert f"{qrl_over_trl['p']:.2f} [{qrl_over_trl['ci'][0]:.2f}, {qrl_over_trl['ci'][1]:.2f}]" == \
        "0.78 [0.33, 1.00]"
    crl_over_mrn = over["ddpg-mrn+her@field"]["crl+her@field"]["final_success"]
    assert crl_over_mrn["ci"][0] < 0.5 < crl_over_mrn["ci"][1]
    text = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "TRL 0.82, 0.74, 0.74; CRL 0.74,\n  0.68, 0.64; MRN 0.66, 0.66, 0.68" in text
    assert "**QRL ends at 0.82, 0.76 and 0.82**" in text and "QRL over TRL is 0.78 [0.33, 1.00]" in text


def test_the_medium_coe_mrn_notes_quote_the_committed_runs():
    """The lab notes', findings' and status numbers of COE on the MRN critic in the medium maze against
    results/her_medium_field (three seeds), its value truth and the folder's rliable report."""
    res = ROOT / "results"
    d = json.loads((res / "her_medium_field" / "her.json").read_text())
    v = "coe-ddpg-insample-twin-junction-mrn+her"
    s = d["summary"][v]
    assert d["missing_runs"] == [] and s["final_success_per_seed"] == [0.1, 0.18, 0.34]
    assert [round(x, 2) for x in s["final_last3_per_seed"]] == [0.11, 0.23, 0.30]
    assert f"{s['detour_set_last3_mean']:.2f}" == "0.05" and d["straight_line_success"] == 0.72
    assert [max(c, key=lambda p: p[1]) for c in d["curves"][v]] == [[30000, 0.36], [54000, 0.42],
                                                                   [54000, 0.5]]
    others = [x for a, r in d["summary"].items() if a != v for x in r["final_success_per_seed"]]
    assert max(s["final_success_per_seed"]) < min(others)
    assert [round(r["wall_seconds"] / 60, 1) for r in d["runs"][v]] == [35.5, 35.6, 36.9]
    by_low = {}
    for r in field_value_rows("her_medium_field"):
        if r["group"] == v:
            by_low.setdefault(r["distance_low"], []).append(r["mean_error_steps"])
    assert [round(sum(x) / len(x)) for _, x in sorted(by_low.items())] == [10, 116, 284, 585]
    pi = json.loads((res / "her_medium_field" / "vs_coe" / "report.json").read_text())["envs"][
        "PointMaze_Medium-v3"]
    over = improvement_by_baseline(pi)
    for base in ("qrl+her@field", "trl+her@field", "crl+her@field", "ddpg-mrn+her@field", "ddpg+her@replay"):
        assert over[base][f"{v}@field"]["final_success"] == {"p": 0.0, "ci": [0.0, 0.0]}, base
    notes = (ROOT / "docs" / "lab-notes.md").read_text().replace("\n  ", " ")
    assert "Finals 0.10, 0.18 and 0.34 (mean 0.21; the last three evaluations 0.11, 0.23 and 0.30)" in notes
    assert "10, 116, 284 and 585 steps too long" in notes and "35.5, 35.6 and 36.9 minutes" in notes
    assert "(0.10, 0.18 and 0.34; mean 0.21, below the straight push's 0.72)" in \
        (ROOT / "docs" / "findings.md").read_text().replace("\n  ", " ")


def test_findings_is_a_report_by_claim():
    """docs/findings.md: at most ~6,000 words; its summary links each claim's section, and each section
    states its claim and has a figure, a table and the results folders behind it; the chronology is on
    the lab notes page, which it links."""
    import re

    text = (ROOT / "docs" / "findings.md").read_text()
    assert len(text.split()) <= 6000
    assert "](lab-notes.md)" in text
    sections = re.split(r"\n## ", text)[1:]
    assert len(sections) >= 7
    summary = text.split("\n## ")[0]
    for section in sections:
        title = section.splitlines()[0]
        anchor = re.sub(r"[^\w\- ]", "", title.lower()).replace(" ", "-")
        assert f"(#{anchor})" in summary, title
        assert "**Claim" in section, title
        assert re.search(r"!\[[^\]]*\]\([^)]+\.png\)", section), title
        assert "\n| --- |" in section or "\n| ---: |" in section, title
        assert "](results/" in section, title


def test_glossary_terms_link_their_first_use_in_prose_only():
    """docs/hooks/glossary_links.py: a term's first use in the prose of a page links its definition; code,
    headings, links, indented blocks and later uses are left alone; every glossary heading has a pattern."""
    import importlib.util

    path = ROOT / "docs" / "hooks" / "glossary_links.py"
    spec = importlib.util.spec_from_file_location("glossary_links", path)
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    assert set(hook.headings((ROOT / "docs" / "glossary.md").read_text())) == set(hook.TERMS)
    page = ("## The junction\n\nA `junction` in code, [a junction](x.md), then the junction cost and a "
            "junction again.\n\n    an indented junction\n\nThe Generator, a generator, straight push.\n")
    out = hook.link_terms(page, "../glossary.md")
    assert out.splitlines()[0] == "## The junction"
    assert ("A `junction` in code, [a junction](x.md), then the [junction cost](../glossary.md#junction) "
            "and a junction again.") in out
    assert "    an indented junction" in out
    assert ("The [Generator](../glossary.md#generator), a generator, "
            "[straight push](../glossary.md#straight-push).") in out
    assert hook.slug("Around-the-wall pairs, detour") == "around-the-wall-pairs-detour"


def test_the_planner_on_qrl_notes_quote_the_committed_scores():
    """The lab notes' and findings' numbers of the landmark planner on QRL's large-maze checkpoints against
    results/her_large_field_planner (coe-mj evaluate --planner files)."""
    folder = ROOT / "results" / "her_large_field_planner"
    d = {p.stem: json.loads(p.read_text()) for p in folder.glob("*.json")}
    assert sorted(d) == [f"qrl+her-seed{s}_{k}" for s in (2, 3, 4) for k in (100, 50)]
    actor = [d[f"qrl+her-seed{s}_100"]["actor_alone"]["eval_success_rate"] for s in (2, 3, 4)]
    final = json.loads((ROOT / "results" / "her_large_field" / "her.json").read_text())["summary"]
    assert actor == [0.68, 0.68, 0.72] == final["qrl+her"]["final_success_per_seed"][2:]  # the runs' own
    planned = {k: [d[f"qrl+her-seed{s}_{k}"]["eval_success_rate"] for s in (2, 3, 4)] for k in (100, 50)}
    assert planned == {100: [0.56, 0.62, 0.7], 50: [0.68, 0.5, 0.76]}
    assert all(d[f"qrl+her-seed{s}_{k}"]["planner"]["planner_landmarks"] == k
               for s in (2, 3, 4) for k in (100, 50))
    notes, findings = ((ROOT / "docs" / n).read_text() for n in ("lab-notes.md", "findings.md"))
    assert "| 3 | 0.68 | 0.62 | 0.50 | 0.46 / 0.50 / 0.32 |" in notes
    assert "| mean | 0.69 | 0.63 | 0.65 | |" in notes
    assert "ends at 0.56, 0.62 and 0.70 with 100 landmarks (mean 0.63) and 0.68, 0.50 and 0.76 with 50 " \
        "(0.65)" in findings.replace("\n  ", " ")


def escape_draw_means(folder: Path, run: str, kind: str, seeds) -> list[float]:
    """Per seed, the mean success of a run's three escape draws (``escapes/RUN-seedS_KIND_drawD.json``)."""
    return [sum(json.loads((folder / "escapes" / f"{run}-seed{s}_{kind}_draw{d}.json").read_text())
                ["eval_success_rate"] for d in range(3)) / 3 for s in seeds]


def heldout500(folder: Path, run: str, seeds, of: str = "") -> list[float]:
    """Per seed, a run's success on the 500 fresh pairs (``heldout500/RUN-seedS{of}_heldout500.json``;
    ``of="_average"``: its averaged actor's), each file checked to be that evaluation: 500 episodes,
    reset seed 1,200,003, no escapes."""
    files = [json.loads((folder / "heldout500" / f"{run}-seed{s}{of}_heldout500.json").read_text())
             for s in seeds]
    assert all(d["episodes"] == 500 and d["pairs_seed"] == 1_200_003 and not d["stall_escape_steps"]
               for d in files)
    return [d["eval_success_rate"] for d in files]


def mean_over_run(curves) -> float:
    """The mean over runs of each run's mean success over its evaluations."""
    return sum(sum(y for _, y in c) / len(c) for c in curves) / len(curves)


def test_the_collapse_notes_quote_the_penalised_run():
    """DDPG+HER's seed 4 at one update per env step: dead without the input penalty (her_large_utd),
    learning with it (her_large_utd_ddpg4_preact), as the lab notes say."""
    res = ROOT / "results"
    utd = json.loads((res / "her_large_utd" / "her.json").read_text())
    dead = utd["curves"]["ddpg+her"]
    pen = json.loads((res / "her_large_utd_ddpg4_preact" / "her.json").read_text())
    assert "--set preact_l2=0.001" in pen["command"] and pen["updates_per_step"] == 1
    curve = pen["curves"]["ddpg+her"][0]
    assert curve[0] == [14000, 0.16] and curve[-1] == [62000, 0.54]
    assert [x for x, _ in curve] == [x for x, _ in dead[4][:len(curve)]]
    assert max(y for _, y in dead[4][:len(curve)]) <= 0.08
    others = [dict(c)[62000] for c in dead[:4]]
    assert (min(others), max(others)) == (0.44, 0.56)
    notes = (ROOT / "docs" / "lab-notes.md").read_text().replace("\n  ", " ")
    assert "0.16 at 14k and 0.54 at 62k env steps, level with seeds 0–3 without the penalty there " \
        "(0.44–0.56)" in notes
    # run on to 400k from the 62k checkpoint: the same curve, then level with seeds 0-3 without it
    far = json.loads((res / "her_large_utd_ddpg4_preact400" / "her.json").read_text())
    s = far["summary"]["ddpg+her"]
    assert far["curves"]["ddpg+her"][0][:len(curve)] == curve and far["steps"] == 400_000
    assert [f"{s[k]:.2f}" for k in ("final_success_mean", "final_last3_mean", "detour_set_last3_mean")] == \
        ["0.74", "0.67", "0.37"] and round(s["wall_seconds_mean"] / 60, 1) == 43.5
    base = utd["summary"]["ddpg+her"]
    span = [f"{min(x[:4]):.2f}–{max(x[:4]):.2f}" for x in (
        base["final_success_per_seed"], base["final_last3_per_seed"], base["detour_set_last3_per_seed"])]
    assert span == ["0.58–0.68", "0.57–0.68", "0.30–0.50"]
    assert "it ends at 0.74 (last three 0.67; around the wall, last three 0.37), where seeds 0–3 " \
        "without the penalty end at 0.58–0.68 (last three 0.57–0.68; around the wall 0.30–0.50); " \
        "43.5 minutes" in notes


def test_the_layer_norm_notes_quote_the_committed_runs():
    """The lab notes', findings', status and README's numbers of the layer-normalised critic in the large
    maze against results/her_large_ln (five seeds: its comparison, its report against her_large_utd, 500
    held-out pairs) and her_large_utd's five runs without it."""
    coe = "coe-ddpg-insample-twin-junction+her"
    utd, ln = (ROOT / "results" / f for f in ("her_large_utd", "her_large_ln"))
    one, her = (json.loads((f / "her.json").read_text()) for f in (utd, ln))
    assert "--set critic_layer_norm=true" in her["command"] and her["updates_per_step"] == 1
    s, base = her["summary"][coe], one["summary"][coe]
    assert s["final_success_per_seed"] == [0.84, 0.9, 0.84, 0.92, 0.86]
    assert [f"{s[k]:.2f}" for k in ("final_success_mean", "final_last3_mean", "detour_set_last3_mean",
                                    "mean_over_evals")] == ["0.87", "0.87", "0.79", "0.76"]
    assert round(s["wall_seconds_mean"] / 60) == 93
    assert s["steps_to_90"] == [326_000, 294_000, 238_000, 206_000, None]
    assert [max(y for _, y in c) for c in her["curves"][coe]] == [0.94, 0.9, 0.94, 0.98, 0.86]
    # without: the five runs (only seed 0 ever reached 0.90, at 342k); four of five seeds end higher with it
    assert base["final_success_per_seed"] == [0.78, 0.76, 0.88, 0.74, 0.76]
    finals = zip(s["final_success_per_seed"], base["final_success_per_seed"], strict=True)
    assert sum(a > b for a, b in finals) == 4
    assert base["steps_to_90"] == [342_000] + [None] * 4
    assert [f"{base[k]:.2f}" for k in ("final_success_mean", "final_last3_mean", "detour_set_last3_mean")] \
        == ["0.78", "0.79", "0.65"]
    assert round(base["wall_seconds_mean"] / 60) == 45
    assert f"{mean_over_run(one['curves'][coe]):.2f}" == "0.68"
    pi = json.loads((ln / "vs_utd" / "report.json").read_text())["envs"]["PointMaze_Large-v3"]
    over = improvement_by_baseline(pi)[f"{coe}@utd"][f"{coe}@ln"]["final_success"]
    assert over["p"] == 0.88 and [round(x, 2) for x in over["ci"]] == [0.6, 1.0]
    fresh, without = heldout500(ln, coe, range(5)), heldout500(utd, coe, range(5))
    assert fresh == [0.858, 0.882, 0.912, 0.936, 0.886] and f"{sum(fresh) / 5:.3f}" == "0.895"
    assert all(a > b for a, b in zip(fresh, without, strict=True)) and f"{sum(without) / 5:.2f}" == "0.82"
    notes = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "| with the layer-normalised critic | 5 | 0.84, 0.90, 0.84, 0.92, 0.86 | 0.87 | 0.87 | 0.79 | " \
        "0.76 | 0.86, 0.88, 0.91, 0.94, 0.89 (0.895) | 93 |" in notes
    assert "| without | 5 | 0.78, 0.76, 0.88, 0.74, 0.76 | 0.78 | 0.79 | 0.65 | 0.68 | " \
        "0.85, 0.84, 0.86, 0.75, 0.82 (0.82) | 45 |" in notes
    assert "0.88 [0.60, 1.00]" in notes and "at 326k, 294k, 238k and 206k" in notes.replace("\n  ", " ")
    for page in ("findings.md", "status.md"):
        assert "0.87 on five seeds" in (ROOT / "docs" / page).read_text().replace("\n  ", " ")
    assert "0.87 on five seeds (0.895 on 500 fresh pairs)" in \
        (ROOT / "README.md").read_text().replace("\n  ", " ")


def test_the_layer_norm_ddpg_notes_quote_the_committed_runs():
    """The lab notes', findings', status and README's numbers of the layer-normalised critic on DDPG+HER in
    the large maze against results/her_large_ln (five seeds beside COE's, its report with three
    baselines, 500 held-out pairs) and her_large_utd's DDPG+HER runs without it."""
    coe, ddpg = "coe-ddpg-insample-twin-junction+her", "ddpg+her"
    utd, ln = (ROOT / "results" / f for f in ("her_large_utd", "her_large_ln"))
    one, her = (json.loads((f / "her.json").read_text()) for f in (utd, ln))
    assert her["missing_runs"] == [] and len(her["recorded_runs"]) == 5
    s, base = her["summary"][ddpg], one["summary"][ddpg]
    assert s["final_success_per_seed"] == [0.86, 0.88, 0.74, 0.76, 0.74]
    assert base["final_success_per_seed"] == [0.68, 0.58, 0.6, 0.6, 0.06]
    assert min(s["final_success_per_seed"]) > max(base["final_success_per_seed"])
    row = [f"{x[k]:.2f}" for x in (s, base) for k in ("final_success_mean", "final_last3_mean",
                                                       "detour_set_last3_mean")]
    assert row == ["0.80", "0.76", "0.55", "0.50", "0.50", "0.31"]
    assert [f"{mean_over_run(d['curves'][ddpg]):.2f}" for d in (her, one)] == ["0.69", "0.47"]
    assert [round(x["wall_seconds_mean"] / 60) for x in (s, base)] == [34, 22]
    assert s["steps_to_90"] == [None] * 5  # no DDPG+HER run reaches 0.90; four COE runs do
    assert [max(y for _, y in c) for c in her["curves"][ddpg]] == [0.88, 0.88, 0.84, 0.86, 0.88]
    assert sum(x is not None for x in her["summary"][coe]["steps_to_90"]) == 4
    fresh, without, coe500 = heldout500(ln, ddpg, range(5)), heldout500(utd, ddpg, range(5)), \
        heldout500(ln, coe, range(5))
    assert [f"{x:.2f}" for x in fresh] == ["0.81", "0.84", "0.69", "0.73", "0.72"]
    assert [f"{sum(x) / 5:.2f}" for x in (fresh, without)] == ["0.76", "0.52"]
    assert min(coe500) == 0.858 and max(fresh) == 0.844
    pi = improvement_by_baseline(json.loads((ln / "vs_utd" / "report.json").read_text())
                                 ["envs"]["PointMaze_Large-v3"])
    assert pi[f"{ddpg}@ln"][f"{coe}@ln"]["final_success"] == {"p": 0.78, "ci": [0.4, 1.0]}
    assert pi[f"{ddpg}@ln"][f"{coe}@ln"]["env_steps_to_90"] == {"p": 0.9, "ci": [0.7, 1.0]}
    assert pi[f"{ddpg}@utd"][f"{ddpg}@ln"]["final_success"] == {"p": 1.0, "ci": [1.0, 1.0]}
    notes = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "| DDPG+HER, with the layer-normalised critic | 5 | 0.86, 0.88, 0.74, 0.76, 0.74 | 0.80 | " \
        "0.76 | 0.55 | 0.69 | 0.81, 0.84, 0.69, 0.73, 0.72 (0.76) | 34 |" in notes
    assert "| DDPG+HER, without | 5 | 0.68, 0.58, 0.60, 0.60, 0.06 | 0.50 | 0.50 | 0.31 | 0.47 | " \
        "0.68, 0.57, 0.62, 0.64, 0.08 (0.52) | 22 |" in notes
    flat = notes.replace("\n  ", " ")
    assert "0.78 [0.40, 1.00]" in flat and "0.90 [0.70, 1.00]" in flat and "1.00 [1.00, 1.00]" in flat
    assert "(0.86 the lowest against 0.84 the highest; means 0.895 and 0.76)" in flat
    findings = (ROOT / "docs" / "findings.md").read_text().replace("\n   ", " ")
    assert "from 0.50 to 0.80 on five seeds" in findings
    assert "0.80 on five seeds (from 0.50; 0.76 on the fresh pairs; COE over it 0.78 [0.40, 1.00])" in \
        (ROOT / "docs" / "status.md").read_text().replace("\n  ", " ")
    assert "and DDPG+HER more, to 0.80 (0.76 on the fresh pairs)" in \
        (ROOT / "README.md").read_text().replace("\n  ", " ")


def test_the_averaged_actor_notes_quote_the_committed_runs():
    """The lab notes', findings', status and README's numbers of the averaged actor in the large maze
    against results/her_large_average (five seeds): its runs train as her_large_ln's seeds (the same
    curves), the averaged actor's finals, last three, around the wall and 500 fresh pairs."""
    res = ROOT / "results"
    v = "coe-ddpg-insample-twin-junction+her"
    seeds = (0, 1, 2, 3, 4)
    d = json.loads((res / "her_large_average" / "her.json").read_text())
    assert d["missing_runs"] == [] and d["updates_per_step"] == 1
    assert "eval_actor_average_updates=4000" in d["command"] and "critic_layer_norm=true" in d["command"]
    ln = json.loads((res / "her_large_ln" / "her.json").read_text())
    assert d["curves"][v] == ln["curves"][v][:len(seeds)]  # the same training, bit for bit
    s = d["summary"][v]
    assert s["final_success_per_seed"] == [0.84, 0.9, 0.84, 0.92, 0.86]
    assert s["average_final_success_per_seed"] == [0.96, 0.92, 0.94, 0.94, 0.86]
    assert [f"{s[k]:.2f}" for k in ("average_final_success_mean", "average_final_last3_mean",
                                    "average_detour_set_last3_mean", "final_success_mean",
                                    "final_last3_mean", "detour_set_last3_mean", "mean_over_evals")] == \
        ["0.92", "0.92", "0.85", "0.87", "0.87", "0.79", "0.76"]
    assert [f"{x:.2f}" for x in s["average_final_last3_per_seed"]] == ["0.95", "0.90", "0.94", "0.95", "0.86"]
    assert s["average_steps_to_90"] == [230000, 182000, 214000, 182000, None]
    assert s["steps_to_90"] == [326000, 294000, 238000, 206000, None]
    runs = d["runs"][v]
    assert f"{mean_over_run([r['average_curve'] for r in runs]):.2f}" == "0.79"
    higher = [sum(b[1] > a[1] for a, b in zip(c, r["average_curve"], strict=True))
              for c, r in zip(d["curves"][v], runs, strict=True)]
    lower = [sum(b[1] < a[1] for a, b in zip(c, r["average_curve"], strict=True))
             for c, r in zip(d["curves"][v], runs, strict=True)]
    assert higher == [35, 38, 32, 34, 29] and lower == [10, 8, 11, 11, 9]
    assert all(len(c) == 49 for c in d["curves"][v])
    last10 = [[y for _, y in r["average_curve"][-10:]] for r in runs]
    assert [(min(x), max(x)) for x in last10] == \
        [(0.88, 0.96), (0.88, 0.94), (0.88, 0.94), (0.94, 0.98), (0.82, 0.86)]
    assert [(min(y for _, y in c[-10:]), max(y for _, y in c[-10:])) for c in d["curves"][v]] == \
        [(0.78, 0.94), (0.82, 0.9), (0.76, 0.94), (0.9, 0.98), (0.8, 0.86)]
    assert [round(r["wall_seconds"] / 60) for r in runs] == [107, 105, 75, 78, 83]
    folder = res / "her_large_average"
    plain, avg = heldout500(folder, v, seeds), heldout500(folder, v, seeds, of="_average")
    assert plain == [0.858, 0.882, 0.912, 0.936, 0.886] == heldout500(res / "her_large_ln", v, seeds)
    assert avg == [0.928, 0.916, 0.966, 0.942, 0.884]
    assert [f"{sum(x) / len(x):.2f}" for x in (plain, avg)] == ["0.89", "0.93"]
    assert json.loads((folder / "heldout500" / f"{v}-seed0_average_heldout500.json").read_text())[
        "policy"].endswith("actor_average.pt")
    rep = json.loads((folder / "vs_field" / "report.json").read_text())["envs"]["PointMaze_Large-v3"]
    pi = {b: p[f"{v}~average@avg"]["final_success"] for b, p in
          [(rep["baseline"], rep["probability_of_improvement"])] + list(rep["more_baselines"].items())}
    assert {b: (f"{x['p']:.2f}", [f"{c:.2f}" for c in x["ci"]]) for b, x in pi.items()} == {
        "qrl+her@field": ("1.00", ["1.00", "1.00"]),
        "ddpg+her@ln": ("0.94", ["0.76", "1.00"]),
        "trl+her@trlln": ("1.00", ["1.00", "1.00"]),
        "crl+her@field": ("1.00", ["1.00", "1.00"]),
        "ddpg-mrn+her@field": ("1.00", ["1.00", "1.00"]),
        f"{v}@ln": ("0.88", ["0.60", "1.00"])}
    m = rep["variants"][f"{v}~average@avg"]["metrics"]["final_success"]
    assert m["per_run"] == s["average_final_success_per_seed"]
    assert (f"{m['iqm']:.2f}", [f"{c:.2f}" for c in m["ci"]]) == ("0.93", ["0.88", "0.95"])
    notes = (ROOT / "docs" / "lab-notes.md").read_text()
    flat = notes.replace("\n  ", " ")
    findings = (ROOT / "docs" / "findings.md").read_text().replace("\n   ", " ")
    status = (ROOT / "docs" / "status.md").read_text().replace("\n  ", " ")
    readme = (ROOT / "README.md").read_text().replace("\n  ", " ")
    assert "| the averaged actor | 5 | 0.96, 0.92, 0.94, 0.94, 0.86 | 0.92 | 0.92 | 0.85 | 0.79 | " \
        "0.928, 0.916, 0.966, 0.942, 0.884 (0.93) |" in notes
    assert "| the actor (the same runs) | 5 | 0.84, 0.90, 0.84, 0.92, 0.86 | 0.87 | 0.87 | 0.79 | 0.76 | " \
        "0.858, 0.882, 0.912, 0.936, 0.886 (0.89) |" in notes
    assert "averaged actor scores higher at 35, 38, 32, 34 and 29, lower at 10, 8, 11, 11 and 9" in flat
    assert "0.88–0.96, 0.88–0.94, 0.88–0.94, 0.94–0.98 and 0.82–0.86 (seeds 0–4), where the actor moves " \
        "over 0.78–0.94, 0.82–0.90, 0.76–0.94, 0.90–0.98 and 0.80–0.86" in flat
    assert "first reaches 90% at 230k, 182k, 214k and 182k env steps on seeds 0–3 and never on seed 4 " \
        "(the actor at 326k, 294k, 238k and 206k, and never)" in flat
    assert "Its IQM final is 0.93 [0.88, 0.95]" in flat
    assert "normalised critic ends at 0.96, 0.92, 0.94, 0.94 and 0.86 on five seeds (mean 0.92; 0.84, " \
        "0.90, 0.84, 0.92 and 0.86 with the last actor; 0.93 on 500 fresh pairs)" in findings
    assert "0.96, 0.92, 0.94, 0.94 and 0.86 on seeds 0–4 (mean 0.92; the actor 0.84, 0.90, 0.84, 0.92 " \
        "and 0.86; 0.928, 0.916, 0.966, 0.942 and 0.884 on 500 fresh pairs)" in status
    assert "ends at 0.92 on five seeds (0.96, 0.92, 0.94, 0.94, 0.86; 0.87 without; 0.93 on 500 fresh " \
        "pairs)" in readme


def test_the_layer_norm_trl_notes_quote_the_committed_runs():
    """The lab notes', findings' and status numbers of TRL with the layer-normalised critic in the large
    maze against results/her_large_field_ln (five seeds), its 500 held-out pairs, its value truth and its
    rliable report against her_large_field's TRL and her_large_replay's COE and DDPG+HER."""
    res = ROOT / "results"
    d = json.loads((res / "her_large_field_ln" / "her.json").read_text())
    assert d["missing_runs"] == [] and d["updates_per_step"] == 0.25
    s = d["summary"]["trl+her"]
    assert s["final_success_per_seed"] == [0.6, 0.56, 0.7, 0.74, 0.7]
    assert f"{s['final_success_mean']:.2f} {s['final_last3_mean']:.2f} {s['detour_set_last3_mean']:.2f}" == \
        "0.66 0.66 0.44"
    assert all(x is None for x in s["steps_to_90"])
    assert [round(r["wall_seconds"] / 60, 1) for r in d["runs"]["trl+her"]] == [27.3, 28.8, 26.9, 22.0, 21.4]
    plain = json.loads((res / "her_large_field" / "her.json").read_text())["summary"]["trl+her"]
    assert plain["final_success_per_seed"] == [0.56, 0.5, 0.54, 0.4, 0.32]
    assert [f"{plain[k]:.2f}" for k in ("final_success_mean", "final_last3_mean", "detour_set_last3_mean")] \
        == ["0.46", "0.45", "0.29"]
    held = heldout500(res / "her_large_field_ln", "trl+her", range(5))
    assert [f"{x:.2f}" for x in held] == ["0.55", "0.61", "0.67", "0.69", "0.75"]
    far = [r["mean_abs_error_steps"] for r in results("her_large_field_ln/values_large_field_ln.json")
           if r["distance_low"] == 160]
    assert round(sum(far) / len(far)) == 199
    pi = json.loads((res / "her_large_field_ln" / "vs_field" / "report.json").read_text())["envs"][
        "PointMaze_Large-v3"]
    over = improvement_by_baseline(pi)
    assert over["trl+her@field"]["trl+her@ln"]["final_success"] == {"p": 0.98, "ci": [0.92, 1.0]}
    for base, text in (("coe-ddpg-insample-twin-junction+her@replay", "0.24 [0.00, 0.62]"),
                       ("ddpg+her@replay", "0.64 [0.24, 1.00]")):
        p = over[base]["trl+her@ln"]["final_success"]
        assert f"{p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]" == text and p["ci"][0] < 0.5 < p["ci"][1]
    notes = (ROOT / "docs" / "lab-notes.md").read_text().replace("\n  ", " ")
    assert "| TRL, with the layer-normalised critic | 5 | 0.60, 0.56, 0.70, 0.74, 0.70 | 0.66 | 0.66 | " \
        "0.44 | 25 |" in notes
    assert "0.98 [0.92, 1.00]" in notes and "0.55, 0.61, 0.67, 0.69 and 0.75 (mean 0.65)" in notes
    assert "199 steps of mean |error| at 160–199 true steps" in notes
    findings = (ROOT / "docs" / "findings.md").read_text().replace("\n   ", " ")
    assert "from 0.46 to 0.66 on five seeds" in findings
    assert "0.66 on five seeds (from 0.46)" in (ROOT / "docs" / "status.md").read_text()
    assert "with `critic_layer_norm=true` TRL ends at 0.66 in the large maze instead of 0.46" in \
        (ROOT / "docs" / "field-agents.md").read_text().replace("\n", " ")


def test_the_two_updates_notes_quote_the_committed_runs():
    """The lab notes' numbers of two updates per env step in the large maze against results/her_large_utd2
    (its comparison, its report against her_large_utd, the escapes) and the 500 held-out pairs of both
    folders' final checkpoints."""
    coe = "coe-ddpg-insample-twin-junction+her"
    utd, utd2 = (ROOT / "results" / f for f in ("her_large_utd", "her_large_utd2"))
    one, two = (json.loads((f / "her.json").read_text()) for f in (utd, utd2))
    s2 = two["summary"][coe]
    assert two["updates_per_step"] == 2 and s2["final_success_per_seed"] == [0.74, 0.78]
    assert [f"{s2[k]:.2f}" for k in ("final_success_mean", "final_last3_mean", "mean_over_evals")] == \
        ["0.76", "0.80", "0.73"]
    same = one["curves"][coe][:2]  # seeds 0 and 1 at one update per env step
    assert f"{sum(c[-1][1] for c in same) / 2:.2f}" == "0.77"
    assert f"{mean_over_run(same):.2f}" == "0.72"
    assert [max(y for _, y in c) for c in two["curves"][coe]] == [0.88, 0.86]
    # minutes per run, both parts of the resumed runs, against one update per env step
    assert [round(x["wall_seconds_mean"] / 60) for x in (s2, one["summary"][coe])] == [136, 45]
    pi = json.loads((utd2 / "vs_utd" / "report.json").read_text())["envs"]["PointMaze_Large-v3"]
    over = improvement_by_baseline(pi)[f"{coe}@utd"][f"{coe}@utd2"]["final_success"]
    assert over["p"] == 0.4 and [round(x, 2) for x in over["ci"]] == [0.0, 0.9]

    def escapes(folder: Path, kind: str) -> str:
        return f"{sum(escape_draw_means(folder, coe, kind, (0, 1))) / 2:.2f}"

    assert [escapes(utd2, k) for k in ("fixed", "heldout")] == ["0.87", "0.88"]
    assert [escapes(utd, k) for k in ("fixed", "heldout")] == ["0.90", "0.86"]

    assert heldout500(utd2, coe, range(2)) == [0.812, 0.764]
    coe500, ddpg500 = heldout500(utd, coe, range(5)), heldout500(utd, "ddpg+her", range(5))
    assert [f"{x:.2f}" for x in coe500] == ["0.85", "0.84", "0.86", "0.75", "0.82"]
    assert [f"{x:.2f}" for x in ddpg500] == ["0.68", "0.57", "0.62", "0.64", "0.08"]
    assert [f"{sum(x) / len(x):.2f}" for x in (coe500, ddpg500)] == ["0.82", "0.52"]
    assert max(coe500) < 0.9
    notes = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "A run costs about 136 minutes here against 45" in notes
    assert "| 2 updates per env step | 2 | 0.74, 0.78 | 0.76 | 0.80 | 0.73 | 0.87 / 0.88 | " \
        "0.81, 0.76 (0.79) |" in notes
    assert "| 1 update per env step, the same seeds | 2 | 0.78, 0.76 | 0.77 | 0.79 | 0.72 | 0.90 / 0.86 | " \
        "0.85, 0.84 (0.84) |" in notes
    assert f"{one['summary'][coe]['mean_over_evals']:.2f}" == "0.68"
    assert "| 1 update per env step | 5 | 0.78, 0.76, 0.88, 0.74, 0.76 | 0.78 | 0.79 | 0.68 | " \
        "0.88 / 0.84 | 0.85, 0.84, 0.86, 0.75, 0.82 (0.82) |" in notes


def test_the_more_updates_notes_quote_the_committed_runs():
    """The lab notes', findings' and README's numbers of one update per env step in the large maze
    against results/her_large_utd (its comparison, its report against her_large_replay, the escapes)."""
    folder = ROOT / "results" / "her_large_utd"
    her = json.loads((folder / "her.json").read_text())
    coe, ddpg = her["summary"]["coe-ddpg-insample-twin-junction+her"], her["summary"]["ddpg+her"]
    assert coe["final_success_per_seed"] == [0.78, 0.76, 0.88, 0.74, 0.76]
    assert ddpg["final_success_per_seed"] == [0.68, 0.58, 0.6, 0.6, 0.06]
    assert [f"{x['final_success_mean']:.2f}" for x in (coe, ddpg)] == ["0.78", "0.50"]
    assert [f"{x['final_last3_mean']:.2f}" for x in (coe, ddpg)] == ["0.79", "0.50"]
    assert round(coe["detour_set_last3_mean"], 2) == 0.65 and round(ddpg["detour_set_last3_mean"], 2) == 0.31
    pi = json.loads((folder / "vs_replay" / "report.json").read_text())["envs"]["PointMaze_Large-v3"]
    over = improvement_by_baseline(pi)
    coe_over = over["coe-ddpg-insample-twin-junction+her@replay"]["coe-ddpg-insample-twin-junction+her@utd"]
    assert coe_over["final_success"] == {"p": 1.0, "ci": [1.0, 1.0]}
    ddpg_over = over["ddpg+her@replay"]["ddpg+her@utd"]["final_success"]
    assert ddpg_over["p"] == 0.38 and [round(x, 2) for x in ddpg_over["ci"]] == [0.0, 0.78]
    # the DDPG+HER run that never learned (seed 4): at 0.06-0.08 at every evaluation, under the straight push
    never = her["curves"]["ddpg+her"][4]
    assert len(never) == 49 and max(x for _, x in never) <= 0.08
    esc = {p.stem: json.loads(p.read_text())["eval_success_rate"]
           for p in (folder / "escapes").glob("*.json")}

    def per_seed(run: str, kind: str) -> list[float]:
        return escape_draw_means(folder, run, kind, range(5))

    fixed, held = (per_seed("coe-ddpg-insample-twin-junction+her", k) for k in ("fixed", "heldout"))
    assert [round(x, 2) for x in fixed] == [0.91, 0.89, 0.93, 0.81, 0.89] and round(sum(fixed) / 5, 2) == 0.88
    assert [round(x, 2) for x in held] == [0.9, 0.83, 0.85, 0.76, 0.88] and round(sum(held) / 5, 2) == 0.84
    assert [esc[f"coe-ddpg-insample-twin-junction+her-seed{s}_heldout_plain"] for s in range(5)] == \
        [0.76, 0.75, 0.82, 0.7, 0.79]
    ddpg_fixed, ddpg_held = (per_seed("ddpg+her", k) for k in ("fixed", "heldout"))
    assert [round(x, 2) for x in ddpg_fixed] == [0.83, 0.76, 0.83, 0.78, 0.09]
    assert round(sum(ddpg_fixed) / 5, 2) == 0.66
    assert [round(x, 2) for x in ddpg_held] == [0.77, 0.7, 0.78, 0.75, 0.08]
    assert round(sum(ddpg_held) / 5, 2) == 0.62
    assert [esc[f"ddpg+her-seed{s}_heldout_plain"] for s in range(5)] == [0.65, 0.54, 0.6, 0.47, 0.05]
    notes = (ROOT / "docs" / "lab-notes.md").read_text()
    assert "| COE's best form | 1 | 5 | 0.78, 0.76, 0.88, 0.74, 0.76 | 0.78 | 0.79 | 0.65 |" in notes
    assert "| DDPG+HER | 1 | 5 | 0.68, 0.58, 0.60, 0.60, 0.06 | 0.50 | 0.50 | 0.31 |" in notes
    assert "COE's five checkpoints score 0.91, 0.89, 0.93, 0.81 and 0.89 on the fixed set (mean 0.88)" in \
        notes.replace("\n  ", " ")
    assert "with the escapes COE reaches 0.88 on the fixed set and 0.84 on held-out pairs" in \
        (ROOT / "README.md").read_text().replace("\n  ", " ")

"""``coe-mj report``: results as the field reports them (Agarwal et al., "Deep RL at the Edge of the
Statistical Precipice", NeurIPS 2021), through their library, rliable.

Over a sweep folder or any folder of run folders (a folder holding ``config.json`` and
``metrics.jsonl``), runs are grouped by (env, variant): the variant is the run folder's name without its
``-seedN`` suffix (the sweep's and the reproduction scripts' layout ``VARIANT-seedS``). Per env:

* the final evaluation success (the last epoch's ``eval_success_rate``) and the task's own metric —
  for Table 2 runs (``stop_when_solved``) the epochs to the first solved epoch, an unsolved run
  counting as ``epochs + 1``; for the others the env steps to 50% and to 90% evaluation success, a
  run that never gets there counting as its last env step plus one epoch's steps (both censored the
  way the project's Table 2 summaries are) — as the interquartile mean (IQM) with a 95% stratified
  bootstrap interval;
* the probability of improvement of each variant over ``--baseline`` on both, with its interval
  (for the metrics where lower is better, improvement means lower);
* sample-efficiency curves (IQM of evaluation success against env steps with the interval band; a
  run stopped at its solved epoch keeps its last evaluation) and a performance profile of final
  success, as PNG;
* ``report.md`` and ``report.json`` (every number, the runs used, the command, the git revision).

With one env a "task" in rliable's sense is that env, so the stratified bootstrap resamples runs.
Every bootstrap draws from numpy's global random state seeded with ``--seed`` (:func:`numpy_seeded`;
rliable's bootstraps ignore the ``random_state`` they are given), so a report is reproducible: each
variant's IQM interval from a stream of its own, over its runs in seed order, so that it does not
depend on the process it is made in, the order the runs were found in, nor on which other variants
share the report. Reports made before this (git revisions before the one that says so in
``docs/status.md``) drew from whatever state the process had: the same runs give intervals that
differ by a few hundredths.
"""

from __future__ import annotations

import contextlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coe_base.errors import ConfigError

SEED_SUFFIX = re.compile(r"-seed\d+$")
TAG = re.compile(r"[A-Za-z0-9_-]+")  # a TAG=DIR folder's tag


@dataclass
class Run:
    path: Path
    env: str
    variant: str
    config: dict[str, Any]
    rows: list[dict[str, Any]]

    @property
    def final_success(self) -> float:
        return float(self.rows[-1]["eval_success_rate"])

    @property
    def table2(self) -> bool:
        return bool(self.config.get("stop_when_solved", False))


def split_tag(root: Path | str) -> tuple[str | None, Path]:
    """``TAG=DIR`` as ``(TAG, DIR)``; a plain ``DIR`` (one that exists as given) as ``(None, DIR)``."""
    text = str(root)
    if "=" not in text or Path(text).is_dir():
        return None, Path(text)
    tag, _, folder = text.partition("=")
    if not TAG.fullmatch(tag):
        raise ConfigError(f"{text!r}: a tagged folder is TAG=DIR with a TAG of letters, digits, '-' or '_', "
                          f"got the tag {tag!r}")
    return tag, Path(folder)


def find_runs(roots: list[Path], alternates: bool = False) -> list[Run]:
    """Every run folder under ``roots`` (a folder with ``config.json`` and ``metrics.jsonl``); a folder
    holding a ``compare_her.py`` result (``her.json``) gives that comparison's evaluation curves
    instead, SB3's runs among them, and its own run folders are not read twice. A root given as
    ``TAG=DIR`` names its variants ``VARIANT@TAG``, so that two folders holding the same variants (the
    same agent with and without a switch, say) are compared rather than pooled. ``alternates``: each
    run's second readings of the same agent (compare's ``ALTERNATES``: the averaged actor, act-time
    stall escapes), where it logged them at every evaluation, as the variant ``VARIANT~KIND``."""
    from coe_mj.training.checkpoint import read_config, read_metrics

    runs, empty = [], []
    for given in roots:
        tag, root = split_tag(given)
        if not root.is_dir():
            raise ConfigError(f"{str(root)!r} is not a folder")
        found = len(runs)
        comparisons = sorted(root.rglob("her.json"))
        for her in comparisons:
            try:
                d = json.loads(her.read_text())
                runs += runs_from_curves(d["env"], d["curves"], int(d["eval_every"]), name=str(her.parent))
                if alternates:
                    runs += runs_from_curves(d["env"], alternate_curves_of(d.get("runs", {})),
                                             int(d["eval_every"]), name=str(her.parent))
            except (ValueError, KeyError, TypeError) as e:
                raise ConfigError(f"{str(her)!r} is not a compare_her result: {type(e).__name__}: "
                                  f"{e}") from None
        for cfg_file in sorted(root.rglob("config.json")):
            d = cfg_file.parent
            if any(c.parent in d.parents for c in comparisons):
                continue
            if not (d / "metrics.jsonl").is_file():
                continue
            rows = read_metrics(d)
            config = read_config(d)
            if not rows:
                empty.append(str(d))
                continue
            missing = [k for k in ("env_steps", "eval_success_rate") if k not in rows[-1]]
            if missing:
                raise ConfigError(f"{str(d)!r}: metrics.jsonl rows lack {missing}")
            run = Run(d, str(config.get("env")), SEED_SUFFIX.sub("", d.name), config, rows)
            runs.append(run)
            if alternates:  # the run's entry as compare records it, read as a her.json's are
                from coe_mj.experiments.compare import alternate_records

                entry = {run.variant: [alternate_records(rows)]}
                for variant, (curve,) in alternate_curves_of(entry).items():
                    runs.append(Run(d, run.env, variant, config,
                                    [{"epoch": r["epoch"], "env_steps": s, "eval_success_rate": y}
                                     for r, (s, y) in zip(rows, curve, strict=True)]))
        if tag is not None:
            for r in runs[found:]:
                r.variant = f"{r.variant}@{tag}"
    if empty:
        raise ConfigError(f"runs with no finished epoch: {', '.join(empty[:3])}"
                          + (f" and {len(empty) - 3} more" if len(empty) > 3 else ""))
    if not runs:
        raise ConfigError(f"no run folders (config.json + metrics.jsonl) under {', '.join(map(str, roots))}")
    return runs


RUN_NUMBER = re.compile(r"-(?:seed)?(\d+)$")  # VARIANT-seedS (run folders) or VARIANT-I (curves)


def seed_order(run: Run) -> tuple[int, str]:
    """A run's place in its variant: its config's seed, else the number its folder name ends in."""
    seed = run.config.get("seed")
    if not isinstance(seed, int):
        m = RUN_NUMBER.search(run.path.name)
        seed = int(m.group(1)) if m else -1
    return seed, str(run.path)


def epochs_to_solve(run: Run) -> float:
    solved = next((r["epoch"] for r in run.rows if r.get("solved")), None)
    return float(solved if solved is not None else int(run.config.get("epochs", len(run.rows))) + 1)


def steps_to(run: Run, level: float) -> float:
    hit = next((r["env_steps"] for r in run.rows if r["eval_success_rate"] >= level), None)
    if hit is not None:
        return float(hit)
    return float(run.rows[-1]["env_steps"] + int(run.config.get("steps_per_epoch", 0)))


def reached(runs: list[Run], name: str) -> int | None:
    """How many of ``runs`` got to the level of a metric that counts to a level (``None`` for final
    success): a run that never did scores its budget plus one evaluation, so two variants of which no
    run reached it tie by construction, and their tie says nothing."""
    level = {"env_steps_to_50": 0.5, "env_steps_to_90": 0.9}.get(name)
    if name == "epochs_to_solve":
        return sum(any(r.get("solved") for r in run.rows) for run in runs)
    if level is None:
        return None
    return sum(any(r["eval_success_rate"] >= level for r in run.rows) for run in runs)


def metrics_of(runs: list[Run]) -> dict[str, tuple[np.ndarray, bool]]:
    """Per metric name: the runs' scores and whether higher is better."""
    out = {"final_success": (np.array([r.final_success for r in runs]), True)}
    if all(r.table2 for r in runs):
        out["epochs_to_solve"] = (np.array([epochs_to_solve(r) for r in runs]), False)
    else:
        out["env_steps_to_50"] = (np.array([steps_to(r, 0.5) for r in runs]), False)
        out["env_steps_to_90"] = (np.array([steps_to(r, 0.9) for r in runs]), False)
    return out


# config keys that may differ between the runs of one variant: the seed, and what changes no training
# (beside config.LOGGING_FIELDS, which config_differences leaves out itself)
PER_RUN_KEYS = ("seed", "device", "tensorboard", "fused_adam", "value_diagnostics", "planner_eval_every")


def _check_comparable(env: str, variant: str, runs: list[Run]) -> None:
    """The runs of one variant must be one agent over seeds: a config field that differs between them
    (each config read as this code reads it, :func:`coe_mj.training.config.normalised`), apart from
    :data:`PER_RUN_KEYS` and the logging-only fields, is an error rather than a silent pool."""
    from coe_mj.training.config import config_differences, normalised

    kinds = {r.table2 for r in runs}
    if len(kinds) > 1:
        raise ConfigError(f"runs of {env} {variant} mix Table 2 runs (stop_when_solved) and others: they "
                          f"cannot be compared as one group")
    configs = [normalised(r.config) for r in runs]
    keys = sorted({k for c in configs[1:] for k in config_differences(configs[0], c, PER_RUN_KEYS)})
    if keys:
        values = {json.dumps(c.get(keys[0]), sort_keys=True) for c in configs}
        raise ConfigError(f"runs of {env} {variant} differ in {keys[0]} ({', '.join(sorted(values))}): they "
                          f"cannot be compared as one group; give them different folder names, or "
                          f"give each folder a tag (TAG=DIR)")


def curves(runs: list[Run]) -> tuple[np.ndarray, np.ndarray]:
    """Env steps and evaluation success (runs × points) on the steps every run has; a run stopped at
    its solved epoch keeps its last evaluation after it."""
    steps = sorted({r["env_steps"] for run in runs for r in run.rows})
    table = np.full((len(runs), len(steps)), np.nan)
    for i, run in enumerate(runs):
        by_step = {r["env_steps"]: r["eval_success_rate"] for r in run.rows}
        last = None
        end = run.rows[-1]["env_steps"]
        stopped = run.table2 and any(r.get("solved") for r in run.rows)
        for j, s in enumerate(steps):
            if s in by_step:
                last = by_step[s]
            if s <= end or stopped:
                table[i, j] = np.nan if last is None else last
    keep = ~np.isnan(table).any(axis=0)
    return np.array(steps)[keep], table[:, keep]


@contextlib.contextmanager
def numpy_seeded(seed: int):
    """numpy's global random state seeded with ``seed`` inside, the caller's restored after. rliable's
    bootstraps draw their resampled indices with ``np.random.choice`` (``StratifiedBootstrap`` and
    ``StratifiedIndependentBootstrap.update_indices`` in rliable 1.2), whatever ``random_state`` they
    are given, so this is what makes an interval reproducible."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def _interval(scores: dict[str, np.ndarray], func, reps: int, seed: int):
    import warnings

    from rliable import library as rly

    with warnings.catch_warnings(), numpy_seeded(seed):  # arch deprecates random_state; rliable passes it
        warnings.simplefilter("ignore", FutureWarning)
        return rly.get_interval_estimates(scores, func, reps=reps, random_state=np.random.RandomState(seed))


def summarise_env(env: str, groups: dict[str, list[Run]], baselines: list[str], reps: int,
                  seed: int) -> dict[str, Any]:
    """IQMs with intervals per variant; the probability of improvement over the first of ``baselines``
    (``baseline``, ``probability_of_improvement``) and over each further one (``more_baselines``).
    ``baselines``: variants of ``groups`` (:func:`build_report` checks the names)."""
    from rliable import metrics

    per_variant: dict[str, Any] = {}
    scores: dict[str, dict[str, np.ndarray]] = {}
    better: dict[str, bool] = {}
    for v, runs in groups.items():
        _check_comparable(env, v, runs)
        ms = metrics_of(runs)
        scores[v] = {k: x for k, (x, _) in ms.items()}
        better.update({k: hb for k, (_, hb) in ms.items()})
        per_variant[v] = {"runs": len(runs), "run_dirs": [str(r.path) for r in runs], "metrics": {}}
    if len({frozenset(s) for s in scores.values()}) > 1:  # some variants are Table 2 runs, others not
        raise ConfigError(f"{env}: its variants mix Table 2 runs and others; report them separately")
    metric_names = [n for n in ("final_success", "epochs_to_solve", "env_steps_to_50", "env_steps_to_90")
                    if n in next(iter(scores.values()))]
    def iqm(x):
        return np.array([metrics.aggregate_iqm(x)])

    for name in metric_names:
        for v in scores:  # a stream per variant: its interval is its own runs' alone
            point, ci = _interval({v: scores[v][name][:, None]}, iqm, reps, seed)
            per_variant[v]["metrics"][name] = {
                "iqm": float(point[v][0]), "ci": [float(ci[v][0, 0]), float(ci[v][1, 0])],
                "mean": float(scores[v][name].mean()), "per_run": scores[v][name].tolist(),
                "higher_is_better": better[name], "reached": reached(groups[v], name)}
    by_base = {b: improvement_over(b, scores, better, metric_names, reps, seed) for b in baselines}
    first = baselines[0] if baselines else None
    return {"env": env, "baseline": first, "variants": per_variant,
            "probability_of_improvement": by_base.get(first, {}),
            "more_baselines": {b: p for b, p in by_base.items() if b != first}}


def improvement_over(baseline: str, scores: dict[str, dict[str, np.ndarray]], better: dict[str, bool],
                     metric_names: list[str], reps: int, seed: int) -> dict[str, Any]:
    """Per variant other than ``baseline`` and metric: rliable's probability of improvement over it."""

    improvement: dict[str, Any] = {}
    for v in scores:
        if v == baseline:
            continue
        improvement[v] = {}
        for name in metric_names:
            sign = 1.0 if better[name] else -1.0
            improvement[v][name] = probability_of_improvement(sign * scores[v][name],
                                                              sign * scores[baseline][name], reps, seed)
    return improvement


def probability_of_improvement(x: np.ndarray, y: np.ndarray, reps: int = 2000, seed: int = 0
                               ) -> dict[str, Any]:
    """rliable's probability that a run of ``x`` scores above a run of ``y`` (per-run scores, higher is
    better), ``p``, with its 95% stratified-bootstrap interval ``ci``."""
    from rliable import metrics

    pair = {"x": [np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[:, None]]}
    point, ci = _interval(pair, metrics.probability_of_improvement, reps, seed)
    c = np.asarray(ci["x"], dtype=float).reshape(-1)
    return {"p": float(np.asarray(point["x"]).reshape(-1)[0]), "ci": [float(c[0]), float(c[-1])]}


def curve_estimates(groups: dict[str, list[Run]], summary: dict[str, Any], reps: int,
                    seed: int) -> dict[str, Any]:
    """The plotted numbers: per variant the IQM of evaluation success at each env step every run has,
    with its interval, and the performance profile of final success over τ with its interval."""
    from rliable import library as rly
    from rliable import metrics

    out: dict[str, Any] = {"sample_efficiency": {}, "performance_profile": {}}
    for v, runs in groups.items():
        steps, table = curves(runs)
        if not len(steps):
            continue
        def per_step(x):
            return np.array([metrics.aggregate_iqm(x[..., j]) for j in range(x.shape[-1])])

        point, ci = _interval({v: table[:, None, :]}, per_step, reps, seed)
        out["sample_efficiency"][v] = {"env_steps": steps.tolist(), "iqm": point[v].tolist(),
                                       "ci": [ci[v][0].tolist(), ci[v][1].tolist()], "runs": len(runs)}
    taus = np.linspace(0.0, 1.0, 41)
    finals = {v: np.array(s["metrics"]["final_success"]["per_run"])[:, None]
              for v, s in summary["variants"].items()}
    import warnings

    with warnings.catch_warnings(), numpy_seeded(seed):  # its bootstrap draws from numpy's global state
        warnings.simplefilter("ignore", FutureWarning)
        profiles, cis = rly.create_performance_profile(finals, taus, reps=reps)
    for v in finals:
        lo, hi = np.asarray(cis[v][0]).tolist(), np.asarray(cis[v][1]).tolist()
        out["performance_profile"][v] = {"tau": taus.tolist(), "fraction": np.asarray(profiles[v]).tolist(),
                                         "ci": [lo, hi]}
    return out


LABELS = {"final_success": "final success", "epochs_to_solve": "epochs to solve",
          "env_steps_to_50": "env steps to 50%", "env_steps_to_90": "env steps to 90%"}


def _fmt(name: str, x: float) -> str:
    if name == "final_success":
        return f"{x:.2f}"
    return f"{x:.1f}" if name == "epochs_to_solve" else f"{x:,.0f}"


def iqm_cell(name: str, m: dict[str, Any], runs: int) -> str:
    """A metric's IQM with its interval; a single run's score alone (its interval would be a point);
    "not reached" for a level that no run got to (the scores are each run's budget, not a measurement)."""
    if m.get("reached") == 0:
        return "not reached"
    if runs == 1:
        return _fmt(name, m["iqm"])
    return f"{_fmt(name, m['iqm'])} [{_fmt(name, m['ci'][0])}, {_fmt(name, m['ci'][1])}]"


def improvement_cell(name: str, d: dict[str, Any], ours: dict[str, Any], base: dict[str, Any],
                     runs: tuple[int, int]) -> str:
    """A probability of improvement with its interval, or why it has none: "neither reached" when no
    run of either got to the metric's level (both score their budgets: the tie is by construction), no
    interval where a side has one run, "tied" where every run of both scored alike."""
    if ours.get("reached") == 0 and base.get("reached") == 0:
        return "neither reached"
    if min(runs) == 1:
        return f"{d['p']:.2f} (one run: no interval)"
    if d["ci"][0] == d["ci"][1] == 0.5:
        return "tied (every run alike)"
    return f"{d['p']:.2f} [{d['ci'][0]:.2f}, {d['ci'][1]:.2f}]"



def improvement_by_baseline(env_report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """One env's probabilities of improvement as ``baseline → variant → metric → {p, ci}``: over its
    first baseline (``probability_of_improvement``) and each further one (``more_baselines``)."""
    return {env_report["baseline"]: env_report["probability_of_improvement"],
            **env_report.get("more_baselines", {})}

def markdown(report: dict[str, Any]) -> str:
    lines = []
    for env, s in report["envs"].items():
        names = list(next(iter(s["variants"].values()))["metrics"])
        head = " | ".join(f"{LABELS[n]} (IQM [95% CI])" for n in names)
        lines += [f"### {env}", "", f"| variant | runs | {head} |",
                  "| --- | ---: | " + " | ".join("---:" for _ in names) + " |"]
        for v, d in s["variants"].items():
            cells = [iqm_cell(n, d["metrics"][n], d["runs"]) for n in names]
            lines.append(f"| {v} | {d['runs']} | " + " | ".join(cells) + " |")
        for base, table in improvement_by_baseline(s).items():
            if not table:
                continue
            lines += ["", f"Probability of improvement over {base} (95% CI; improvement = lower for "
                          f"epochs and env steps):", "",
                      "| variant | " + " | ".join(LABELS[n] for n in names) + " |",
                      "| --- | " + " | ".join("---:" for _ in names) + " |"]
            for v, d in table.items():
                ours, theirs = s["variants"][v], s["variants"][base]
                cells = [improvement_cell(n, d[n], ours["metrics"][n], theirs["metrics"][n],
                                          (ours["runs"], theirs["runs"])) for n in names]
                lines.append(f"| {v} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [f"IQM: interquartile mean over runs; intervals: 95% stratified bootstrap ({report['reps']} "
              f"draws, rliable). Unsolved Table 2 runs count as epochs + 1; a run that never reaches a "
              f"level counts as its last env step plus one epoch. A single run has no interval.", "",
              f"Made by `{report['command']}`."]
    return "\n".join(lines) + "\n"


def alternate_curves_of(runs: dict[str, list[dict[str, Any]]]) -> dict[str, list[list[tuple[int, float]]]]:
    """A ``her.json``'s alternate evaluation curves (its run entries' ``{kind}_curve``, where every run
    of the variant has one) as ``{"VARIANT~KIND": curves}``, the shape :func:`runs_from_curves` reads."""
    from coe_mj.experiments.compare import ALTERNATES, alternate_curves

    return {f"{v}~{kind}": c for v, entries in runs.items() for kind in ALTERNATES
            if (c := alternate_curves(entries, kind)) is not None}


def runs_from_curves(env: str, curves: dict[str, list[list[tuple[int, float]]]], eval_every: int,
                     name: str = "curve") -> list[Run]:
    """Runs given as evaluation curves (``[(env_steps, success), ...]`` per run and variant), such as
    compare_her's, which holds SB3's runs beside ours."""
    return [Run(Path(f"{name}/{v}-{i}"), env, v, {"steps_per_epoch": eval_every},
                [{"epoch": k + 1, "env_steps": int(s), "eval_success_rate": float(x)}
                 for k, (s, x) in enumerate(curve)])
            for v, per_run in curves.items() for i, curve in enumerate(per_run) if curve]


def build_report(roots: list[Path], out: Path, baseline: str | list[str] | None = None,
                 env: str | None = None, reps: int = 2000, seed: int = 0, plots: bool = True,
                 runs: list[Run] | None = None, stem: str = "report", alternates: bool = False
                 ) -> dict[str, Any]:
    """Write ``OUT/STEM.{md,json}`` and ``OUT/STEM_ENV.png`` for the runs under ``roots`` (or ``runs``);
    ``baseline``: one variant, a list of them or a comma-separated string (the probability of
    improvement over each; the first is the primary one); ``alternates``: see :func:`find_runs`."""
    from coe_mj.artifacts import atomic_write_bytes, atomic_write_json, provenance

    try:
        import rliable  # noqa: F401
    except ImportError as e:
        raise ConfigError(f"coe-mj report needs rliable ({e}); pip install 'coe-mj[report]'") from None
    if reps < 10:
        raise ConfigError(f"--reps must be >= 10, got {reps}")
    runs = find_runs(roots, alternates) if runs is None else runs
    if env is not None:
        envs_there = sorted({r.env for r in runs})
        runs = [r for r in runs if r.env == env]
        if not runs:
            raise ConfigError(f"no runs of {env!r}; the runs are of {', '.join(envs_there)}")
    by_env: dict[str, dict[str, list[Run]]] = {}
    for r in sorted(runs, key=seed_order):
        by_env.setdefault(r.env, {}).setdefault(r.variant, []).append(r)
    baselines = [b for b in baseline.split(",") if b] if isinstance(baseline, str) else list(baseline or [])
    for b in baselines:
        if not any(b in g for g in by_env.values()):
            raise ConfigError(f"baseline {b!r} is not among the variants "
                              f"{', '.join(sorted({v for g in by_env.values() for v in g}))}")
    out = Path(out)
    report: dict[str, Any] = {"envs": {}, "reps": reps, "seed": seed, **provenance()}
    for e, groups in sorted(by_env.items()):
        report["envs"][e] = summarise_env(e, dict(sorted(groups.items())),
                                          [b for b in baselines if b in groups], reps, seed)
    for e, groups in sorted(by_env.items()):
        report["envs"][e]["curves"] = curve_estimates(dict(sorted(groups.items())), report["envs"][e], reps,
                                                      seed)
    if plots:
        from coe_mj.experiments.plots import plot_report

        report["plots"] = []
        for e, s in report["envs"].items():
            path = out / f"{stem}_{e.split('/')[-1]}.png"
            plot_report(e, s["curves"], path)
            report["plots"].append(str(path))
    atomic_write_json(out / f"{stem}.json", report)
    atomic_write_bytes(out / f"{stem}.md", markdown(report).encode())
    return report

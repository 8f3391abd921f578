"""Sweeps: a grid of training runs (envs × variants × seeds × overrides) executed on Ray.

Every job is an ordinary resumable run folder (:func:`coe_mj.training.trainer.train` with its checkpoints), at
``OUT/runs/ENV/VARIANT-seedS``. ``OUT/sweep.json`` is the manifest: the grid, the command, the git
revision, the machine and each job's state (``pending``, ``running``, ``done``, ``failed`` with its
error), rewritten atomically as jobs change.

* With no address, an embedded local Ray starts on this machine (no dashboard), one CPU per job; with
  ``address`` the sweep joins an existing cluster (``ray start --head`` on one machine,
  ``ray start --address HEAD:6379`` on the others; every machine needs this package installed).
* Each job runs with one torch thread: on this project's 2-core machine two one-thread processes
  update at ~2.4× the rate of one two-thread process, while two two-thread processes slow each other
  down many times over.
* A job whose worker dies is retried (``max_retries``) and resumes from its last checkpoint; the sweep
  process itself may be killed at any time: running the same command again skips finished jobs,
  resumes unfinished ones from their checkpoints, and ends with the same metrics as an uninterrupted
  sweep (training resumes exactly; tested with SIGKILL).
"""

from __future__ import annotations

import dataclasses
import os
import re
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from coe_base.errors import ConfigError

MANIFEST = "sweep.json"
#: the file a cluster sweep writes in OUT for a moment, to see which nodes share it (:func:`blind_nodes`)
TOKEN = ".coe-mj-sweep-token"
SPEC_KEYS = {"env", "algo", "seeds", "seed_start", "preset", "epochs", "set", "variants"}
VARIANT_KEYS = {"algo", "set"}


def variant_of(run_name: str) -> str:
    """A run folder's name ``VARIANT-seedN`` (how a sweep names its jobs' folders) → ``VARIANT``."""
    return re.sub(r"-seed\d+$", "", run_name)


def folder_variant(run: Path) -> str:
    """A run folder ``results/FOLDER/runs/VARIANT-seedN`` → ``FOLDER/VARIANT``: its seeds' group when
    runs of several results folders are analysed together (:func:`variant_of` within one folder)."""
    return f"{run.parent.parent.name}/{variant_of(run.name)}"


@dataclass
class Variant:
    """A named configuration: an algorithm and ``key=value`` overrides."""

    name: str
    algo: str
    overrides: list[str] = field(default_factory=list)


@dataclass
class Grid:
    """What a sweep runs: every env × variant × seed, with the shared overrides on top."""

    envs: list[str]
    variants: list[Variant]
    seeds: list[int]
    preset: str = "fast"
    epochs: int | None = None
    overrides: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class Job:
    """One run of a sweep. A training job has ``config`` (a :class:`~coe_mj.training.config.TrainConfig`
    dict);
    a call job (``call``) runs ``module.function(run_dir=..., **kwargs)`` (importing ``module`` from
    the folder ``path`` when one is given) — how the experiments put their own kinds of run (SB3's
    baselines) on the same sweep — and
    is done when ``run_dir/done_file`` holds ``"settings": done_settings``."""

    id: str
    run_dir: Path
    config: dict[str, Any]
    call: dict[str, Any] | None = None


def parse_grid(envs: str, algos: str, seeds: int, seed_start: int = 0, preset: str = "fast",
               epochs: int | None = None, overrides: list[str] | None = None) -> Grid:
    """The grid of the command line: comma lists of envs and algos/variants
    (:mod:`coe_mj.training.variants`)."""
    from coe_mj.training.variants import variant

    variants = [Variant(n, *variant(n, "--algo")) for n in _split("--algo", algos)]
    return _grid(_split("--env", envs), variants, seeds, seed_start, preset, epochs, overrides or [])


def load_spec(path: Path) -> Grid:
    """The grid of a TOML spec::

        env = ["coe_mj/ContinuousGrid-v0"]       # or one string
        seeds = 8
        seed_start = 0                            # optional
        preset = "fast"
        epochs = 30                               # optional
        set = ["stop_when_solved=true"]           # optional, for every job
        [variants.ddpg]
        algo = "ddpg"
        [variants.coe-bounded]
        algo = "coe-ddpg"
        set = ["generator_objective=consistent", "critic_bound=gamma"]
    """
    try:
        spec = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"spec file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as e:  # a folder, unreadable, not text
        raise ConfigError(f"spec file {str(path)!r} cannot be read as text: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"spec file {str(path)!r} is not valid TOML: {e}") from None
    extra = sorted(set(spec) - SPEC_KEYS)
    if extra:
        raise ConfigError(f"unknown key(s) {extra} in {str(path)!r}; allowed: {', '.join(sorted(SPEC_KEYS))}")
    if not spec.get("variants"):
        raise ConfigError(f"{str(path)!r} names no [variants.NAME] table")
    variants = []
    for name, v in spec["variants"].items():
        if not isinstance(v, dict) or "algo" not in v:
            raise ConfigError(f"variant {name!r} in {str(path)!r} needs an algo")
        bad = sorted(set(v) - VARIANT_KEYS)
        if bad:
            raise ConfigError(f"unknown key(s) {bad} in variant {name!r}; allowed: algo, set")
        variants.append(Variant(name, str(v["algo"]), [str(x) for x in v.get("set", [])]))
    envs = spec.get("env", [])
    envs = [envs] if isinstance(envs, str) else list(envs)
    if "seeds" not in spec:
        raise ConfigError(f"{str(path)!r} needs seeds = N")
    return _grid(envs, variants, spec["seeds"], spec.get("seed_start", 0), spec.get("preset", "fast"),
                 spec.get("epochs"), [str(x) for x in spec.get("set", [])])


def _split(flag: str, text: str) -> list[str]:
    items = [x.strip() for x in text.split(",") if x.strip()]
    if not items:
        raise ConfigError(f"{flag} is empty")
    return items


def _grid(envs, variants, seeds, seed_start, preset, epochs, overrides) -> Grid:
    if not envs:
        raise ConfigError("the grid has no env")
    if not isinstance(seeds, int) or seeds < 1:
        raise ConfigError(f"seeds must be a positive integer, got {seeds!r}")
    if not isinstance(seed_start, int) or seed_start < 0:
        raise ConfigError(f"seed start must be a non-negative integer, got {seed_start!r}")
    if epochs is not None and (not isinstance(epochs, int) or epochs < 1):
        raise ConfigError(f"epochs must be a positive integer, got {epochs!r}")
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ConfigError(f"variant names repeat: {names}")
    return Grid(list(envs), list(variants), list(range(seed_start, seed_start + seeds)), preset, epochs,
                list(overrides))


def plan(grid: Grid, out: Path) -> list[Job]:
    """Every job's validated config; an unknown env, algo or field fails here, before anything runs.

    Seed-major order (all envs and variants of seed S before seed S+1), so that a sweep stopped half-way
    holds the same seeds for every variant: its partial results compare like with like."""
    from coe_mj.training.config import apply_overrides, preset_config

    jobs = []
    for seed in grid.seeds:
        for env in grid.envs:
            for v in grid.variants:
                fields = {"env": env, "algo": v.algo, "seed": seed}
                if grid.epochs is not None:
                    fields["epochs"] = grid.epochs
                cfg = apply_overrides(preset_config(grid.preset, **fields), [*v.overrides, *grid.overrides])
                try:
                    cfg.validate()
                except ConfigError as e:
                    raise ConfigError(f"job {env} {v.name} seed {seed}: {e}") from None
                short = env.split("/")[-1]
                jobs.append(Job(f"{short}/{v.name}-seed{seed}", out / "runs" / short / f"{v.name}-seed{seed}",
                                cfg.to_dict()))
    return jobs


def job_done(job: Job) -> bool:
    """Finished: a summary written by a run of this job's config that reached its last epoch (a call
    job: its record file holds its settings)."""
    import json

    if job.call is not None:
        record = job.run_dir / job.call["done_file"]
        try:
            saved = json.loads(record.read_text()) if record.is_file() else {}
            return saved.get("settings") == job.call["done_settings"]
        except ValueError:
            return False
    summary, config = job.run_dir / "summary.json", job.run_dir / "config.json"
    if not (summary.is_file() and config.is_file()):
        return False
    if not same_config(json.loads(config.read_text())["config"], job.config):
        return False
    s = json.loads(summary.read_text())
    return s["epochs_run"] >= job.config["epochs"] or (job.config["stop_when_solved"] and
                                                       s["solved_epoch"] is not None)


def same_config(saved: dict[str, Any], wanted: dict[str, Any]) -> bool:
    """A run's saved config is the job's, read as this version of the code reads it: a field added
    since (a config without it means its default, or its legacy value) does not make a finished run
    unfinished, and logging-only fields do not count."""
    from coe_mj.training.config import config_differences, normalised

    try:
        return not config_differences(normalised(saved), normalised(wanted))
    except (ConfigError, TypeError):
        return False


def run_job(config: dict[str, Any], run_dir: str, call: dict[str, Any] | None = None) -> dict[str, Any]:
    """One job, in a Ray worker (or here): train, or resume from the run folder's checkpoint; or a call
    job's function."""
    import torch

    from coe_mj.training.checkpoint import CHECKPOINT
    from coe_mj.training.config import TrainConfig
    from coe_mj.training.trainer import train

    torch.set_num_threads(1)
    if call is not None:
        import importlib
        import sys

        if call.get("path") and call["path"] not in sys.path:  # a module outside the installed packages
            sys.path.insert(0, call["path"])
        fn = getattr(importlib.import_module(call["module"]), call["function"])
        return fn(run_dir=run_dir, **call["kwargs"])
    cfg = TrainConfig.from_dict(config)
    path = Path(run_dir)
    return train(cfg, path, resume=(path / CHECKPOINT).is_file())


def check_address(address: str, timeout: float = 5.0) -> None:
    """A clear error within ``timeout`` seconds when ``HOST:PORT`` does not answer (``auto`` and
    ``ray://`` addresses are left to Ray)."""
    if address == "auto" or address.startswith("ray://"):
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise ConfigError(f"--address must look like HOST:PORT (or auto), got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as e:
        raise ConfigError(f"Ray address {address} does not answer within {timeout:g} s ({e.strerror or e}); "
                          f"start a head with `ray start --head` there, or leave --address out") from None


def _manifest(out: Path, grid: dict[str, Any], jobs: list[Job], states: dict[str, dict[str, Any]],
              prov: dict[str, Any], sessions: list[dict[str, Any]]) -> None:
    from coe_mj.artifacts import atomic_write_json

    atomic_write_json(out / MANIFEST, {"grid": grid, **prov,
                                       "sessions": sessions, "wall_seconds": sweep_seconds(sessions),
                                       "jobs": [{"id": j.id, "run_dir": str(j.run_dir), **states[j.id]}
                                                for j in jobs]})


def sweep_seconds(sessions: list[dict[str, Any]]) -> float:
    """The sweep's wall time: the sum over the invocations that ran jobs (a resumed sweep adds up)."""
    return float(sum(s.get("seconds", 0.0) for s in sessions))


def run_sweep(grid: Grid, out: Path, address: str | None = None, max_parallel: int | None = None,
              max_retries: int = 3, progress: bool = True, ship_results: bool = False) -> dict[str, Any]:
    """Run every unfinished job of ``grid`` under ``out``; returns the final states. ``ship_results``:
    jobs run in a scratch folder on their node and send their files home (:class:`Collector`)."""
    out = Path(out)
    check_folder(out, grid.to_dict(), adopt=False)  # before planning: a folder of another grid says so
    return run_jobs(plan(grid, out), out, grid.to_dict(), address, max_parallel, max_retries, progress,
                    ship_results=ship_results)


def check_folder(out: Path, grid: dict[str, Any], adopt: bool) -> None:
    """``out`` can hold the sweep of ``grid``: its manifest (if any) is of the same grid, and it holds no
    runs without a manifest (unless ``adopt``)."""
    import json

    manifest = out / MANIFEST
    if manifest.is_file():
        old = json.loads(manifest.read_text()).get("grid")
        if old != json.loads(json.dumps(grid)):
            raise ConfigError(f"{str(out)!r} holds a sweep of a different grid ({MANIFEST}); rerun that "
                              f"sweep's command or choose another --out")
    elif (out / "runs").exists() and not adopt:
        raise ConfigError(f"{str(out)!r} holds runs but no {MANIFEST}: not a sweep folder; choose another "
                          f"--out")


def run_jobs(jobs: list[Job], out: Path, grid: dict[str, Any], address: str | None = None,
             max_parallel: int | None = None, max_retries: int = 3, progress: bool = True,
             adopt: bool = False, ship_results: bool = False) -> dict[str, Any]:
    """Run every unfinished job of ``jobs`` under ``out`` with ``grid`` (any JSON dict) as the sweep's
    identity in its manifest; ``adopt``: a folder of runs made before it was a sweep is taken over
    (its finished runs count as done); ``ship_results``: jobs send their run folders home instead of
    writing ``out`` themselves. On a cluster without ``ship_results``, every node must see ``out``
    (:func:`blind_nodes`), else a :class:`ConfigError` before anything is written. Returns the final
    states."""
    out = Path(out)
    if max_parallel is not None and max_parallel < 1:
        raise ConfigError(f"--max-parallel must be >= 1, got {max_parallel}")
    check_folder(out, grid, adopt)
    try:
        if any(not job_done(j) for j in jobs):
            connect(address, max_parallel)
            blind = blind_nodes(out) if address and not ship_results else []
            if blind:
                raise ConfigError(f"{str(out)!r} is not the same folder on every node: {', '.join(blind)} "
                                  f"cannot see it; mount it on every node at the same path, or pass "
                                  f"--ship-results (jobs send their run folders home)")
        return _run_locked(jobs, out, grid, max_parallel, max_retries, progress, ship_results)
    finally:
        if "ray" in sys.modules and sys.modules["ray"].is_initialized():  # a refusal before the jobs ran
            sys.modules["ray"].shutdown()


def _run_locked(jobs: list[Job], out: Path, grid: dict[str, Any], max_parallel, max_retries, progress,
                ship_results) -> dict[str, Any]:
    import json

    from tqdm import tqdm

    from coe_mj.artifacts import folder_lock, provenance

    with folder_lock(out, "a coe-mj sweep"):  # one sweep per folder; its workers lock their runs
        manifest = out / MANIFEST
        prov = provenance()
        sessions = json.loads(manifest.read_text()).get("sessions", []) if manifest.is_file() else []
        states = {j.id: {"state": "done" if job_done(j) else "pending", "error": None} for j in jobs}
        todo = [j for j in jobs if states[j.id]["state"] != "done"]
        if todo:  # one entry per invocation that runs jobs: when, how long, at which revision
            sessions.append({"started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "seconds": 0.0,
                             "jobs": len(todo), "git_revision": prov.get("git_revision")})
        t0 = time.monotonic()

        def save() -> None:
            if todo:
                sessions[-1]["seconds"] = round(time.monotonic() - t0, 3)
            _manifest(out, grid, jobs, states, prov, sessions)

        save()
        if todo:
            bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="job", desc="sweep",
                       disable=not progress, dynamic_ncols=True)
            _execute(todo, states, save, max_parallel, max_retries, bar, ship_results)
        return states


def connect(address: str | None, max_parallel: int | None) -> None:
    """``ray.init``: the cluster at ``address``, or an embedded local Ray of ``max_parallel`` CPUs (one
    per CPU of this machine by default). Jobs get one torch thread and this folder on their path."""
    if address:
        check_address(address)
        # `ray start --head` (Ray >= 2.60) turns on token authentication and writes the token to
        # ~/.ray/auth_token; a client holding the token must say so before Ray is imported
        if any(os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")) or \
                (Path.home() / ".ray" / "auth_token").is_file():
            os.environ.setdefault("RAY_AUTH_MODE", "token")
    try:
        import ray
    except ImportError:
        raise ConfigError("the sweep runs on Ray, which is not installed: "
                          "pip install 'coe-mj[sweep]'") from None
    from coe_mj.artifacts import COMMAND_ENV, command_line

    env_vars = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                COMMAND_ENV: command_line(),  # the runs' provenance: this command, not Ray's worker's argv
                # the current folder first, as for the driver: a user's agent module (--algo module:Class)
                "PYTHONPATH": os.pathsep.join(p for p in (os.getcwd(), os.environ.get("PYTHONPATH")) if p)}
    # Ray starts workers at niceness 15; beside any other busy process on the machine they then get
    # a sliver of a core (a smoke epoch measured 20x slower). The jobs are this process's work.
    os.environ.setdefault("RAY_worker_niceness", "0")
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "ERROR",
                              "runtime_env": {"env_vars": env_vars}}
    if address:
        del kwargs["include_dashboard"]
        try:
            ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError) as e:
            raise ConfigError(f"cannot join the Ray cluster at {address}: {e}; if its head was started with "
                              f"token authentication, copy its ~/.ray/auth_token here") from None
    else:  # a Ray of its own, even where another runs on this machine (ray.init alone would join that one)
        ray.init(address="local", num_cpus=max_parallel or os.cpu_count() or 1, **kwargs)


def _execute(todo: list[Job], states, save, max_parallel, max_retries, bar, ship_results: bool) -> None:
    """Run ``todo`` on the connected Ray, at most ``max_parallel`` at once (default: the cluster's
    CPUs), updating ``states`` and saving the manifest as jobs change; ends Ray's session."""
    import ray

    try:
        collector = start_collector() if ship_results else None
        job_fn = run_job if collector is None else run_job_shipped
        remote = ray.remote(num_cpus=1, max_retries=max_retries)(job_fn)
        limit = max_parallel or max(1, int(ray.cluster_resources().get("CPU", 1)))
        pending, inflight = list(todo), {}
        counts = {"done": 0, "failed": 0}
        while pending or inflight:
            while pending and len(inflight) < limit:
                job = pending.pop(0)
                args = (job.config, str(job.run_dir), job.call) + ((collector,) if collector else ())
                inflight[remote.remote(*args)] = job
                states[job.id] = {"state": "running", "error": None}
            save()
            bar.set_postfix(running=len(inflight), failed=counts["failed"], refresh=True)
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for ref in ready:
                job = inflight.pop(ref)
                try:
                    ray.get(ref)
                    states[job.id] = {"state": "done", "error": None}
                    if collector is not None:  # what the job's folder sent home
                        states[job.id]["shipped_bytes"] = ray.get(collector.shipped.remote(str(job.run_dir)))
                    counts["done"] += 1
                except Exception as e:  # the job's own error, after Ray's retries
                    cause = getattr(e, "cause", None) or e
                    msg = str(cause).strip().splitlines()
                    states[job.id] = {"state": "failed", "error": f"{type(cause).__name__}: "
                                                                 f"{msg[-1] if msg else ''}"}
                    counts["failed"] += 1
                bar.update(1)
        save()
        bar.set_postfix(running=0, failed=counts["failed"], refresh=True)
    finally:
        bar.close()
        ray.shutdown()


# ---- a cluster without a shared disk -------------------------------------------------------------------
def blind_nodes(out: Path, timeout: float = 60.0) -> list[str]:
    """The alive nodes of the connected cluster that do not see ``out`` as this process does: the
    driver writes a random token to ``OUT/.coe-mj-sweep-token`` and a task pinned to each node reads it
    back. The token (and ``out``, if this call made it) is gone again when it returns."""
    import secrets

    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    made = [p for p in (out, *out.parents) if not p.exists()]
    out.mkdir(parents=True, exist_ok=True)
    token, path = secrets.token_hex(16), out / TOKEN
    path.write_text(token)
    try:
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        probe = ray.remote(num_cpus=0, max_retries=0)(_reads_token)
        refs = [probe.options(scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
                              ).remote(str(path), token) for n in nodes]
        seen = []
        for ref in refs:  # a node that cannot take even this task (gone, draining) can run no job either
            try:
                seen.append(ray.get(ref, timeout=timeout))
            except ray.exceptions.TaskUnschedulableError:
                seen.append(None)
    finally:
        path.unlink(missing_ok=True)
        for p in made:  # innermost first
            try:
                p.rmdir()
            except OSError:
                break
    return [f"node {n['NodeManagerAddress']} ({s[0]})" for n, s in zip(nodes, seen, strict=True)
            if s is not None and not s[1]]


def _reads_token(path: str, token: str) -> tuple[str, bool]:
    try:
        return socket.gethostname(), Path(path).read_text() == token
    except OSError:
        return socket.gethostname(), False


class Collector:
    """The driver's end of ``--ship-results``, a Ray actor on the driver's node: jobs fetch their run
    folder from it when they start (a job retried on another node resumes from what came home) and send
    every file that changed (:class:`Shipper`), which it writes under the run folder atomically. The
    driver stays the only writer of ``OUT``."""

    def __init__(self) -> None:
        self.bytes: dict[str, int] = {}

    def fetch(self, run_dir: str) -> dict[str, bytes]:
        from coe_mj.artifacts import LOCK

        root = Path(run_dir)
        if not root.is_dir():
            return {}
        return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
                if p.is_file() and p.name != LOCK}

    def store(self, run_dir: str, files: list[tuple[str, bytes]]) -> int:
        from coe_mj.artifacts import atomic_write_bytes

        for rel, data in files:
            atomic_write_bytes(Path(run_dir) / rel, data)
            self.bytes[run_dir] = self.bytes.get(run_dir, 0) + len(data)
        return len(files)

    def shipped(self, run_dir: str) -> int:
        return self.bytes.get(run_dir, 0)


def start_collector():
    """A :class:`Collector` actor pinned to this (the driver's) node."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    here = ray.get_runtime_context().get_node_id()
    return ray.remote(num_cpus=0)(Collector).options(
        scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=False)).remote()


class Shipper:
    """Sends the files of a job's scratch folder that changed since the last look (size or mtime) to
    the :class:`Collector`, oldest first, every ``every`` seconds from a thread and once more at the end.
    Files are replaced atomically by the job (checkpoints, metrics), so a look sees whole files."""

    def __init__(self, scratch: Path, run_dir: str, collector, every: float = 1.0):
        self.scratch, self.run_dir, self.collector, self.every = scratch, run_dir, collector, every
        self.seen: dict[str, tuple[int, int]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def sync(self) -> None:
        import ray

        from coe_mj.artifacts import LOCK

        changed = []
        for p in self.scratch.rglob("*"):
            try:
                st = p.stat()
            except FileNotFoundError:  # replaced between the listing and the look
                continue
            if not p.is_file() or p.name == LOCK or ".tmp" in p.name:
                continue
            rel, mark = str(p.relative_to(self.scratch)), (st.st_mtime_ns, st.st_size)
            if self.seen.get(rel) != mark:
                changed.append((st.st_mtime_ns, rel, mark, p))
        files = []
        for _, rel, mark, p in sorted(changed):
            try:
                files.append((rel, p.read_bytes()))
            except FileNotFoundError:
                continue
            self.seen[rel] = mark
        if files:
            ray.get(self.collector.store.remote(self.run_dir, files))

    def _loop(self) -> None:
        while not self._stop.wait(self.every):
            self.sync()

    def __enter__(self) -> Shipper:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.sync()


def run_job_shipped(config: dict[str, Any], run_dir: str, call: dict[str, Any] | None, collector
                    ) -> dict[str, Any]:
    """:func:`run_job` in a scratch folder of this node, seeded with what the run folder already holds
    at the driver (so a retried job resumes from its last epoch there), its files sent home as they
    change (:class:`Shipper`). The scratch folder is removed at the end."""
    import shutil
    import tempfile

    import ray

    scratch = Path(tempfile.mkdtemp(prefix="coe-mj-job-"))
    try:
        for rel, data in ray.get(collector.fetch.remote(run_dir)).items():
            (scratch / rel).parent.mkdir(parents=True, exist_ok=True)
            (scratch / rel).write_bytes(data)
        with Shipper(scratch, run_dir, collector):  # its exit sends what changed last
            return run_job(config, str(scratch), call)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

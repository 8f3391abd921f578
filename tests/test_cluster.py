"""A sweep on a real multi-node Ray cluster (``ray.cluster_utils.Cluster``: a head without CPUs and two
worker nodes of one CPU each, all on this machine, started and ended by this test): the same metrics as
training without Ray, a worker node lost mid-sweep, and (as root, in a private mount namespace) a node
whose view of OUT is an empty folder of its own, which the sweep refuses in one line unless its results
are shipped home."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs ray (the dev extra)")

TIMING = ("wall_seconds", "steps_per_second", "updates_per_second")


def grid(epochs: int = 5):
    """Two short jobs (two seeds of DDPG on the numpy grid, smoke networks, 200 updates an epoch)."""
    from coe_mj.experiments.sweep import parse_grid

    return parse_grid("coe_mj/ContinuousGrid-v0", "ddpg", seeds=2, preset="smoke", epochs=epochs,
                      overrides=["tensorboard=false", "value_diagnostics=false", "updates_per_epoch=200"])


def metrics(run_dir: Path) -> list[dict]:
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def all_metrics(out: Path) -> dict[str, list[dict]]:
    return {p.name: metrics(p) for p in sorted((out / "runs").glob("*/*")) if (p / "metrics.jsonl").is_file()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, list[dict]]:
    """Every job of :func:`grid` trained here, without Ray."""
    from coe_mj.experiments.sweep import plan, run_job

    out = tmp_path_factory.mktemp("reference")
    for job in plan(grid(), out):
        run_job(job.config, str(job.run_dir))
    return all_metrics(out)


@pytest.fixture(scope="module")
def cluster():
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [c.add_node(num_cpus=1) for _ in range(2)]
    c.wait_for_nodes()
    yield c, workers
    c.shutdown()


def test_a_cluster_sweep_equals_training_without_ray(cluster, reference, tmp_path):
    from coe_mj.experiments.sweep import run_sweep

    c, _ = cluster
    states = run_sweep(grid(), tmp_path / "out", address=c.address, progress=False)
    assert all(s["state"] == "done" for s in states.values())
    assert all_metrics(tmp_path / "out") == reference


def test_a_node_lost_mid_sweep_and_the_sweep_still_ends_as_uninterrupted(cluster, reference, tmp_path):
    """One worker node is removed (its own processes) once a job has a checkpoint: its job is retried on
    the other node, resumes from its last epoch, and the sweep's metrics are the uninterrupted ones."""
    from coe_mj.experiments.sweep import run_sweep

    c, workers = cluster
    out = tmp_path / "out"
    result: dict = {}
    thread = threading.Thread(target=lambda: result.update(run_sweep(grid(), out, address=c.address,
                                                                        progress=False)))
    thread.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # both jobs running, one past its first epoch
        rows = [p for p in out.glob("runs/*/*/metrics.jsonl") if p.read_text().count("\n") >= 1]
        if rows:
            break
        time.sleep(0.2)
    assert rows, "no job reached its first epoch"
    import ray

    # the driver may be attached to any node of this one-machine cluster: remove a worker that it is not on
    driver = ray.get_runtime_context().get_node_id()
    lost = next(w for w in workers if w.node_id != driver)
    workers.remove(lost)
    c.remove_node(lost, allow_graceful=False)
    thread.join(timeout=180)
    assert not thread.is_alive()
    assert all(s["state"] == "done" for s in result.values())
    assert all_metrics(out) == reference


def private_out_node(address: str, out: Path, empty: Path) -> subprocess.Popen:
    """A worker node (``ray start --block``) in a private mount namespace where ``out`` is ``empty``. It
    registers as 127.0.0.2, another address than the others', as another machine would: a driver
    attaches to a node of its own address, so the driver (and its Collector) are never this node's.
    (Not 127.0.0.1: Ray turns a localhost address into the machine's own, so that node would register
    as the others do.)"""
    ray_bin = Path(sys.executable).with_name("ray")
    cmd = (f"mount --bind {empty} {out} && exec {ray_bin} start --address={address} --num-cpus=1 "
           f"--node-ip-address=127.0.0.2 --block")
    return subprocess.Popen(["unshare", "-m", "sh", "-c", cmd], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def private_node_alive() -> bool:
    import ray

    return any(n["Alive"] and n["NodeManagerAddress"] == "127.0.0.2" for n in ray.nodes())


def can_unshare() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        r = subprocess.run(["unshare", "-m", "sh", "-c", f"mount --bind {a} {b}"], capture_output=True)
    return r.returncode == 0


@pytest.mark.skipif(not can_unshare(), reason="needs root and unshare -m (a private mount namespace)")
def test_a_node_that_cannot_see_out_is_refused_and_shipping_brings_results_home(cluster, reference, tmp_path):
    import ray

    from coe_base.errors import ConfigError
    from coe_mj.experiments.sweep import run_sweep

    c, _ = cluster
    out, empty = tmp_path / "out", tmp_path / "empty"
    out.mkdir()
    empty.mkdir()
    node = private_out_node(c.address, out, empty)
    try:
        ray.init(address=c.address, log_to_driver=False)
        try:
            # Wait for the private node itself (it registers as 127.0.0.2), not for a count of alive
            # nodes: a worker removed by the test before may still count as alive until its heartbeats
            # time out, and a check that ran before the private node joined would have nothing to refuse.
            deadline = time.monotonic() + 60
            while not private_node_alive() and time.monotonic() < deadline:
                time.sleep(0.3)
            assert private_node_alive(), "the private-OUT node did not join the cluster within 60 s"
        finally:
            ray.shutdown()
        with pytest.raises(ConfigError, match="cannot see it.*--ship-results") as e:
            run_sweep(grid(), out, address=c.address, progress=False)
        assert "\n" not in str(e.value)
        assert list(out.iterdir()) == []  # nothing written there
        states = run_sweep(grid(), out, address=c.address, progress=False, ship_results=True)
        assert all(s["state"] == "done" for s in states.values())
        assert all(s["shipped_bytes"] > 0 for s in states.values())
        assert all_metrics(out) == reference
        assert all((p / "checkpoint.pt").is_file() and (p / "summary.json").is_file()
                   for p in (out / "runs").glob("*/*"))
    finally:
        os.killpg(node.pid, signal.SIGTERM)
        node.wait(timeout=60)


def test_a_sweep_without_an_address_starts_its_own_ray_beside_a_running_cluster(cluster, reference, tmp_path):
    """``ray.init()`` alone joins a Ray already running on the machine (and then refuses ``num_cpus``):
    the embedded sweep asks for a Ray of its own."""
    from coe_mj.experiments.sweep import run_sweep

    states = run_sweep(grid(), tmp_path / "out", max_parallel=2, progress=False)
    assert all(s["state"] == "done" for s in states.values())
    assert all_metrics(tmp_path / "out") == reference

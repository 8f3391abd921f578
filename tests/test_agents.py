"""DDPG and COE-DDPG: targets, the COE-specific updates, determinism, resume, learning, config errors."""

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from agents import make_agent
from coe_base.errors import ConfigError
from coe_mj.training.config import apply_overrides, preset_config
from coe_mj.training.trainer import Trainer, train
from envs.adapter import make_adapter

GAMMA = 0.9


def tiny(algo, env="coe_mj/ContinuousGrid-v0", **kw):
    cfg = preset_config("smoke", algo=algo, env=env, gamma=GAMMA, hidden=4, **kw).validate()
    return cfg, make_agent(cfg, make_adapter(env))


def constant_critic(net, value):
    """Make a network output a constant: zero weights, last bias = logit(value)."""
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.net[-1].bias.fill_(math.log(value / (1 - value)))


def batch(n=6, state_dim=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    r = lambda *s: torch.rand(*s, generator=g) * 10 - 5  # noqa: E731
    return {"state": r(n, state_dim), "action": torch.rand(n, 2, generator=g) * 2 - 1,
            "next_state": r(n, state_dim), "goal": r(n, 2), "next_achieved": r(n, 2),
            "terminal": torch.tensor([True, False] * (n // 2))}


def test_targets_on_constant_nets_match_hand_values():
    _, ddpg = tiny("ddpg")
    _, coe = tiny("coe-ddpg")
    for agent in (ddpg, coe):
        constant_critic(agent.critic_t, 0.8)
    b = batch()
    term = b["terminal"]
    # DDPG: gamma on success, else gamma * Q_t(s', mu_t(s', g), g) = 0.9 * 0.8
    np.testing.assert_allclose(ddpg.critic_target(b).numpy(), np.where(term, 0.9, 0.72), rtol=1e-6)
    # COE: gamma on success, else Q_t(s, a, m) * Q_t(m, mu_t(m, g), g) = 0.8 * 0.8
    np.testing.assert_allclose(coe.critic_target(b).numpy(), np.where(term, 0.9, 0.64), rtol=1e-6)


@pytest.mark.parametrize("env", ["coe_mj/ContinuousGrid-v0", "coe_mj/PointMassGrid-v0"])
def test_coe_target_composes_through_the_target_generator_subgoal(env):
    """The batched, stacked implementation against the formula evaluated one transition at a time."""
    cfg, coe = tiny("coe-ddpg", env=env)
    ad = coe.adapter
    b = batch(state_dim=ad.state_dim, seed=1)
    y = coe.critic_target(b)
    for i in range(len(y)):
        s, a, g = b["state"][i:i + 1], b["action"][i:i + 1], b["goal"][i:i + 1]
        with torch.no_grad():
            m = coe.generator_t(s, a, g)
            ms = ad.goal_to_state(m)
            assert ms.shape[-1] == ad.state_dim and torch.all(ms[:, 2:] == 0)
            expect = coe.critic_t(s, a, m) * coe.critic_t(ms, coe.actor_t(ms, g), g)
        want = GAMMA if b["terminal"][i] else expect.item()
        assert y[i].item() == pytest.approx(want, rel=1e-5)


def test_generator_objective_switch_changes_the_first_state():
    torch.manual_seed(1)  # the tiny nets' initial weights, whatever ran before in this process
    cfg, coe = tiny("coe-ddpg")
    b = batch(seed=2)
    b["terminal"][:] = False
    values = {}
    for objective in ("paper", "consistent"):
        coe.cfg = apply_overrides(cfg, [f"generator_objective={objective}"])
        torch.manual_seed(0)
        first = b["next_state"] if objective == "paper" else b["state"]
        with torch.no_grad():
            m = coe.generator(b["state"], b["action"], b["goal"])
            to_m, from_m, _ = coe.factors(first, b["action"], m, b["goal"])
        values[objective] = (to_m * from_m).mean().item()
        state = {k: v.clone() for k, v in coe.generator.state_dict().items()}
        value = coe.extra_steps(b)["subgoal_value"]
        assert value == pytest.approx(values[objective], rel=1e-5)
        coe.generator.load_state_dict(state)
    assert values["paper"] != values["consistent"]


def filled_trainer(algo, tmp_path, steps=2000, **kw):
    cfg = preset_config("smoke", algo=algo, **kw).validate()
    tr = Trainer(cfg, tmp_path)
    from tqdm import tqdm

    tr._bar = tqdm(disable=True)
    tr.collect(steps, epoch=0, learn=False)
    return tr


def test_bellman_generator_initialisation_fits_the_next_state(tmp_path):
    tr = filled_trainer("coe-ddpg", tmp_path, generator_init_steps=300)
    b = tr.sample()

    def error():
        with torch.no_grad():
            m = tr.agent.generator_t(b["state"], b["action"], b["goal"])
        return (m - b["next_achieved"]).norm(dim=1).mean().item()

    before = error()
    out = tr.agent.prepare(tr.sample)
    assert out["generator_init_loss_last"] < 0.05 * out["generator_init_loss_first"]
    # the target Generator now models the next position: 10x closer than untrained (~14 -> ~1.4 units
    # for the smoke net after 300 steps; larger nets and more steps fit closer)
    assert error() < 0.15 * before
    assert tr.agent.prepare(tr.sample) == {}  # once only


@pytest.mark.parametrize("mode", ["separate", "joint"])
def test_grounding_loss_falls(tmp_path, mode):
    tr = filled_trainer("coe-ddpg", tmp_path, grounding=mode, generator_init_steps=20)
    tr.agent.prepare(tr.sample)
    losses = [tr.agent.update(tr.sample())["grounding_loss"] for _ in range(300)]
    assert np.mean(losses[-30:]) < 0.2 * np.mean(losses[:10])
    b = tr.sample()
    with torch.no_grad():
        q = tr.agent.critic(b["state"], b["action"], b["next_achieved"])
    assert abs(q.mean().item() - tr.cfg.gamma) < 0.05


QUICK = {"updates_per_epoch": 100, "steps_per_epoch": 500}
DETERMINISTIC = ("epoch", "env_steps", "updates", "episodes", "success_rate", "eval_success_rate",
                 "critic_loss", "actor_loss", "grounding_loss", "generator_loss")


def metrics(run_dir):
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return [{k: r[k] for k in DETERMINISTIC if k in r} for r in rows]


ENV_OF = {"ddpg": "coe_mj/ContinuousGrid-v0", "coe-ddpg": "coe_mj/ContinuousGrid-v0",
          "dqn": "coe_mj/ContinuousGridDiscrete-v0", "coe-dqn": "coe_mj/ContinuousGridDiscrete-v0"}


@pytest.mark.parametrize("algo", list(ENV_OF))
def test_two_runs_with_the_same_seed_give_identical_metrics(tmp_path, algo):
    cfg = preset_config("smoke", algo=algo, env=ENV_OF[algo], epochs=2, **QUICK)
    train(cfg, tmp_path / "a")
    train(cfg, tmp_path / "b")
    assert metrics(tmp_path / "a") == metrics(tmp_path / "b")
    train(apply_overrides(cfg, ["seed=1"]), tmp_path / "c")
    assert metrics(tmp_path / "a") != metrics(tmp_path / "c")


@pytest.mark.parametrize("algo", list(ENV_OF))
def test_resume_ends_with_the_metrics_of_an_uninterrupted_run(tmp_path, algo):
    cfg = preset_config("smoke", algo=algo, env=ENV_OF[algo], epochs=3, **QUICK)
    train(cfg, tmp_path / "full")
    train(cfg, tmp_path / "cut", stop_after=1)
    assert len(metrics(tmp_path / "cut")) == 1
    train(cfg, tmp_path / "cut", resume=True)
    assert metrics(tmp_path / "cut") == metrics(tmp_path / "full")
    summary = json.loads((tmp_path / "cut" / "summary.json").read_text())
    assert summary["epochs_run"] == 3 and (tmp_path / "cut" / "learning_curve.png").stat().st_size > 0


def test_a_finished_run_extended_to_more_epochs_equals_a_longer_run(tmp_path):
    """compare_her's longer budgets resume finished runs: training to 1 epoch and then on to 2 must give
    the run that was trained to 2 from the start (nothing but the end depends on ``epochs``)."""
    cfg = preset_config("smoke", algo="coe-ddpg", her="future", subgoals="in-sample", composition="max",
                        epochs=2, **QUICK)
    train(cfg, tmp_path / "full")
    train(dataclasses.replace(cfg, epochs=1), tmp_path / "short")
    train(cfg, tmp_path / "short", resume=True)
    assert metrics(tmp_path / "short") == metrics(tmp_path / "full")


def test_sigkill_loses_at_most_the_epoch_in_flight(tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "coe_mj.cli", "train", "--preset", "smoke", "--epochs", "40",
           "--out", str(run), "--set", "updates_per_epoch=100"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not ((run / "metrics.jsonl").exists()
                                          and len(metrics(run)) >= 2):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(metrics(run))
    assert 2 <= done < 40
    out = subprocess.run([sys.executable, "-m", "coe_mj.cli", "train", "--resume", str(run),
                          "--epochs", str(done + 2)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    epochs = [m["epoch"] for m in metrics(run)]
    assert epochs == list(range(1, done + 3))


@pytest.mark.parametrize("algo", ["ddpg", "coe-ddpg"])
def test_smoke_preset_learns_on_an_easy_grid(tmp_path, algo):
    """An 8x8 square: within 2,400 updates the success rate on the fixed evaluation set rises well
    above the untrained policy's (2% here)."""
    cfg = preset_config("smoke", algo=algo, env_kwargs={"half_size": 4.0}, eval_episodes=50)
    tr = Trainer(cfg, tmp_path)
    before = tr.evaluate()
    tr.run()
    rows = metrics(tmp_path)
    assert max(r["eval_success_rate"] for r in rows) >= before + 0.25, (before, rows)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "coe_mj.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("args, words", [
    (["--algo", "sac"], "unknown algo 'sac'; allowed: ddpg, coe-ddpg, dqn, coe-dqn"),
    (["--env", "Nope-v1"], "unknown env 'Nope-v1'"),
    (["--preset", "huge"], "unknown preset 'huge'; allowed: smoke, fast, paper"),
    (["--set", "gamma=1.0"], "gamma must be in (0, 1), got 1.0"),
    (["--set", "gamma=0"], "gamma must be in (0, 1), got 0.0"),
    (["--set", "hidden=0"], "hidden must be a positive integer, got 0"),
    (["--set", "batch_size=-3"], "batch_size must be a positive integer, got -3"),
    (["--set", "nope=1"], "unknown config field 'nope'"),
    (["--set", "hidden=big"], "hidden='big' is not a valid int"),
    (["--epochs", "0"], "epochs must be a positive integer, got 0"),
])
def test_bad_config_is_one_line_and_status_2(tmp_path, args, words):
    out = run_cli("train", "--out", str(tmp_path / "r"), *args)
    assert out.returncode == 2, out.stderr
    assert words in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_resume_without_checkpoint_and_reusing_a_run_folder(tmp_path):
    out = run_cli("train", "--resume", str(tmp_path))
    assert out.returncode == 2 and "no config.json" in out.stderr
    (tmp_path / "config.json").write_text(json.dumps({"config": preset_config("smoke").to_dict()}))
    out = run_cli("train", "--resume", str(tmp_path))
    assert out.returncode == 2 and "cannot resume: no checkpoint.pt" in out.stderr
    train(preset_config("smoke", epochs=1, **QUICK), tmp_path / "r")
    out = run_cli("train", "--preset", "smoke", "--out", str(tmp_path / "r"))
    assert out.returncode == 2 and "already holds a run" in out.stderr


def test_video_from_a_checkpoint_draws_the_generator_subgoal(tmp_path):
    from coe_mj.training.checkpoint import policy_from_checkpoint
    from coe_mj.training.video import record_video

    train(preset_config("smoke", algo="coe-ddpg", epochs=1, **QUICK), tmp_path / "r")
    ad = make_adapter("coe_mj/ContinuousGrid-v0")
    policy = policy_from_checkpoint(tmp_path / "r", ad)
    obs, _ = ad.make_env().reset(seed=0)
    action, subgoal = policy(obs)
    assert action.shape == (2,) and subgoal.shape == (2,)
    assert np.all(np.abs(subgoal) <= 20)
    s = record_video("coe_mj/ContinuousGrid-v0", str(tmp_path / "r"), 1, tmp_path / "v.mp4", progress=False)
    assert s["frames"] >= 2
    with pytest.raises(ConfigError, match="trained on"):
        policy_from_checkpoint(tmp_path / "r", make_adapter("coe_mj/PointMassGrid-v0"))


@pytest.mark.parametrize("env", ["coe_mj/PointMassGrid-v0", "PointMaze_UMaze-v3"])
def test_training_runs_on_the_physics_envs(tmp_path, env):
    cfg = preset_config("smoke", algo="coe-ddpg", env=env, epochs=1, updates_per_epoch=50)
    s = train(cfg, tmp_path)
    assert s["epochs_run"] == 1 and s["updates"] == 50
    if env.startswith("PointMaze"):
        assert cfg.her == "future" and cfg.gamma == 0.99


def test_tensorboard_events_hold_the_metrics_scalars(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from coe_mj.training.trainer import tensorboard_scalars

    run = tmp_path / "r"
    train(preset_config("smoke", epochs=2, **QUICK), run, stop_after=1)
    train(preset_config("smoke", epochs=2, **QUICK), run, resume=True)  # a resume appends, no duplicates
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    acc = EventAccumulator(str(run))
    acc.Reload()
    tags = acc.Tags()["scalars"]
    want = {}
    for row in rows:
        for tag, v in tensorboard_scalars(row).items():
            want.setdefault(tag, []).append((row["env_steps"], v))
    assert "eval/eval_success_rate" in tags and "train/critic_loss" in tags
    assert any(t.startswith("values/mean_abs_error_steps/") for t in tags)
    assert set(tags) == set(want)
    for tag, points in want.items():
        got = [(e.step, e.value) for e in acc.Scalars(tag)]
        assert [s for s, _ in got] == [s for s, _ in points], tag
        np.testing.assert_allclose([v for _, v in got], [v for _, v in points], rtol=1e-6)


def test_no_tensorboard_writes_no_event_files(tmp_path):
    train(preset_config("smoke", epochs=1, tensorboard=False, **QUICK), tmp_path / "r")
    assert not list((tmp_path / "r").glob("events.out.tfevents.*"))
    assert (tmp_path / "r" / "metrics.jsonl").is_file()


def test_the_plain_step_fallback_agrees_with_the_direct_step(monkeypatch):
    """Where torch lacks the fused kernel the direct step calls (agents/optim.py's FUSED_KERNEL), Adam
    takes torch's own step(): the same parameters after 20 steps, bit for bit."""
    import agents.optim
    from agents.base import Adam, step

    def trained(fused_kernel: bool):
        monkeypatch.setattr(agents.optim, "FUSED_KERNEL", fused_kernel)
        torch.manual_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.ReLU(), torch.nn.Linear(16, 1))
        opt = Adam(net.parameters(), lr=1e-2)
        g = torch.Generator().manual_seed(1)
        for _ in range(20):
            step(opt, net(torch.randn(32, 3, generator=g)).pow(2).mean())
        return [p.detach().clone() for p in net.parameters()]

    for p, q in zip(trained(True), trained(False), strict=True):
        assert torch.equal(p, q)


def test_direct_adam_step_is_torchs_fused_adam_bit_for_bit():
    """agents.base.Adam.direct_step (what step/step_only call) against torch.optim.Adam(fused=True).step:
    the same parameters and states after 30 steps, through a checkpoint round trip and a step where one
    parameter has no gradient (taken by torch's own step)."""
    import io

    from agents.base import Adam, step, step_only

    def net():
        torch.manual_seed(0)
        return torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.ReLU(), torch.nn.Linear(16, 1))

    ref, ours = net(), net()
    ref_opt = torch.optim.Adam(ref.parameters(), lr=1e-2, fused=True)
    our_opt = Adam(ours.parameters(), lr=1e-2)
    g = torch.Generator().manual_seed(1)
    for i in range(30):
        x = torch.randn(32, 3, generator=g)
        ref_opt.zero_grad(set_to_none=True)
        ref(x).pow(2).mean().backward()
        if i == 20:  # a parameter without a gradient: torch skips it, and so must we
            ref[2].bias.grad = None
            our_opt.zero_grad()
            ours(x).pow(2).mean().backward()
            ours[2].bias.grad = None
            our_opt.direct_step()
        elif i % 2:
            step(our_opt, ours(x).pow(2).mean())
        else:
            step_only(our_opt, ours(x).pow(2).mean())
        ref_opt.step()
        if i == 10:
            buf = io.BytesIO()
            torch.save(our_opt.state_dict(), buf)
            buf.seek(0)
            our_opt.load_state_dict(torch.load(buf))
    for p, q in zip(ref.parameters(), ours.parameters(), strict=True):
        assert torch.equal(p, q)
        for key in ("step", "exp_avg", "exp_avg_sq"):
            assert torch.equal(ref_opt.state[p][key], our_opt.state[q][key])
    assert float(our_opt.state[ours[2].bias]["step"]) == 29.0


def test_agents_build_and_update_without_importing_torch_dynamo():
    """agents.base.Adam skips torch._disable_dynamo's import of torch._dynamo (seconds per process):
    building COE-DDPG, updating it and a checkpoint round trip of its optimisers leave it unimported."""
    code = (
        "import sys, torch\n"
        "from agents import make_agent\n"
        "from coe_mj.training.config import preset_config\n"
        "from envs.adapter import make_adapter\n"
        "cfg = preset_config('smoke', algo='coe-ddpg', hidden=8).validate()\n"
        "agent = make_agent(cfg, make_adapter(cfg.env))\n"
        "n = 16\n"
        "b = {k: torch.rand(n, 2) for k in ('state', 'action', 'next_state', 'goal', 'next_achieved')}\n"
        "b['terminal'] = torch.zeros(n, dtype=bool)\n"
        "agent.update(b)\n"
        "agent.update(b)\n"
        "agent.critic_opt.load_state_dict(agent.critic_opt.state_dict())\n"
        "print('torch._dynamo' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert out.stdout.strip() == "False", out.stdout + out.stderr

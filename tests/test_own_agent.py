"""A user's agent class from a module outside the repository trains through the same trainer
(``--algo module:Class``), resumes, is evaluated on the protocol, and a class that breaks the protocol
is refused in one line."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from coe_mj.cli import main

AGENT = textwrap.dedent('''
    import numpy as np
    import torch
    from agents.protocol import AgentBase


    class PushAgent(AgentBase):
        """A linear policy regressed onto the direction to the goal (a test agent, not a method)."""

        name = "push"

        def __init__(self, cfg, adapter):
            super().__init__(cfg, adapter)
            self.net = torch.nn.Linear(adapter.state_dim + adapter.goal_dim, adapter.action_dim)
            self.opt = torch.optim.Adam(self.net.parameters(), lr=1e-2)
            self.prepared = 0

        def prepare(self, sample):
            self.prepared += 1
            assert sample()["state"].shape[0] == self.cfg.batch_size
            return {}

        def act(self, state, goal, noise_std=0.0, rng=None):
            x = torch.as_tensor(np.concatenate([state, goal], -1), dtype=torch.float32)
            with torch.no_grad():
                a = self.net(x).numpy()
            if noise_std > 0:
                a = a + rng.normal(0.0, noise_std, a.shape)
            return np.clip(a, self.adapter.action_low, self.adapter.action_high)

        def update(self, b):
            target = (b["goal"] - b["state"][:, :2]).clamp(-1, 1)
            loss = ((self.net(torch.cat([b["state"], b["goal"]], -1)) - target) ** 2).mean()
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            return {"push_loss": loss.item()}

        def value(self, state, goal):
            d = np.abs(goal - state[:, :2]).max(-1)
            return self.gamma ** np.maximum(d - 0.5, 1.0)

        def modules(self):
            return {"net": self.net, "opt": self.opt}


    class NoUpdate(AgentBase):
        def act(self, state, goal, noise_std=0.0, rng=None):
            return np.zeros((len(state), 2))

        def modules(self):
            return {}


    def towards(obs):
        return np.clip(obs["desired_goal"] - obs["achieved_goal"], -1, 1)
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """``my_agents.py`` in a folder outside the repository, the current folder (as a user runs it)."""
    home = tmp_path / "home"
    home.mkdir()
    (home / "my_agents.py").write_text(AGENT)
    monkeypatch.chdir(home)
    monkeypatch.setattr(sys, "path", list(sys.path))  # the loader may add the current folder
    yield home
    sys.modules.pop("my_agents", None)


SMOKE = ["--env", "coe_mj/ContinuousGrid-v0", "--preset", "smoke", "--set", 'env_kwargs={"half_size": 4.0}',
         "--set", "updates_per_epoch=60", "--no-tensorboard"]


def test_a_user_agent_trains_resumes_and_is_evaluated(user_module, capsys):
    run = user_module / "runs" / "push"
    assert main(["train", "--algo", "my_agents:PushAgent", *SMOKE, "--epochs", "1", "--out", str(run)]) == 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    # 60 updates spread over the epoch's env steps (the float budget may carry the last one over)
    assert [r["epoch"] for r in rows] == [1] and rows[0]["updates"] in (59, 60)
    assert rows[0]["push_loss"] > 0 and 0.0 <= rows[0]["eval_success_rate"] <= 1.0
    assert rows[0]["values"] and rows[0]["eval_success_by_distance"]  # the diagnostics read its value()
    cfg = json.loads((run / "config.json").read_text())["config"]
    assert cfg["algo"] == "my_agents:PushAgent"
    assert main(["train", "--resume", str(run), "--epochs", "2"]) == 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2] and rows[-1]["updates"] in (119, 120)
    out = user_module / "eval.json"
    capsys.readouterr()
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", str(run),
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["kind"] == "run (my_agents:PushAgent)" and result["episodes"] == cfg["eval_episodes"]
    assert "straight_push" in result and "eval_success_by_distance" in result


def test_a_callable_policy_from_the_user_module_is_evaluated(user_module):
    out = user_module / "eval.json"
    assert main(["evaluate", "--env", "coe_mj/ContinuousGrid-v0", "--policy", "my_agents:towards",
                 "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    # pushing straight at the goal, written by the user: the straight push's numbers exactly
    ref = result["straight_push"]
    assert result["eval_success_rate"] == ref["eval_success_rate"]
    assert result["eval_success_by_distance"] == ref["eval_success_by_distance"]


@pytest.mark.parametrize("algo, message", [
    ("my_agents:NoUpdate", "NoUpdate lacks update"),
    ("my_agents:Missing", "has no class 'Missing'"),
    ("no_such_module:Agent", "no module 'no_such_module'"),
    ("my_agents:", "a user agent is named package.module:Class"),
])
def test_a_broken_agent_is_one_line(user_module, capsys, algo, message):
    assert main(["train", "--algo", algo, *SMOKE, "--epochs", "1", "--out", "runs/x"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (user_module / "runs" / "x").exists()


def test_a_user_agent_is_a_variant_of_the_comparisons_and_sweeps(user_module, tmp_path):
    from coe_mj.experiments.compare import ours
    from coe_mj.experiments.sweep import parse_grid, plan
    from coe_mj.training.variants import variant

    assert ours("my_agents:PushAgent+her") == ("my_agents:PushAgent", [])
    assert ours("my_agents:PushAgent") is None and ours("nope+her") is None  # HER is part of the name there
    assert variant("my_agents:PushAgent") == ("my_agents:PushAgent", [])
    grid = parse_grid("coe_mj/ContinuousGrid-v0", "ddpg,my_agents:PushAgent", 1, 0, "smoke", 1, [])
    jobs = plan(grid, tmp_path / "sweep")
    assert [j.config["algo"] for j in jobs] == ["ddpg", "my_agents:PushAgent"]
    with pytest.raises(Exception, match="NoUpdate lacks update"):
        plan(parse_grid("coe_mj/ContinuousGrid-v0", "my_agents:NoUpdate", 1, 0, "smoke", 1, []),
             tmp_path / "s2")

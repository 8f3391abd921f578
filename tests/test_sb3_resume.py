"""An SB3 run's checkpoint (coe_mj.experiments.sb3_resume): what is saved comes back exactly, the buffer's
episode in progress is truncated so that every stored step can be sampled, other settings start again,
and a file that would run code is refused."""

import io
import os

import numpy as np
import pytest
import torch

from coe_base.errors import ConfigError
from coe_mj.experiments.sb3_resume import resume_sb3, save_sb3
from envs.adapter import make_adapter

pytest.importorskip("sb3_contrib")


def tqc(seed: int = 3):
    from sb3_contrib import TQC
    from stable_baselines3 import HerReplayBuffer

    env = make_adapter("coe_mj/ContinuousGrid-v0").make_env()
    return TQC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
               replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
               learning_starts=100, batch_size=32, buffer_size=2000, seed=seed, device="cpu",
               train_freq=4, policy_kwargs={"net_arch": [16, 16]})


def test_a_resumed_tqc_holds_what_was_saved(tmp_path):
    model = tqc()
    model.learn(total_timesteps=440, progress_bar=False)  # train_freq 4: 440 steps, mid-episode
    file = tmp_path / "sb3_checkpoint.pt"
    settings = {"env": "grid", "steps": 440}
    save_sb3(file, model, settings, {"curve": [[440, 0.5]], "env_steps": 440})
    np_state, torch_state = np.random.get_state(), torch.get_rng_state()
    buf = model.replay_buffer
    assert buf.pos == 440 and buf._current_ep_start[0] < 440  # an episode is in progress

    np.random.seed(0)
    fresh = tqc()
    assert resume_sb3(file, fresh, settings) == {"curve": [[440, 0.5]], "env_steps": 440}
    for name, tensor in model.policy.state_dict().items():
        assert torch.equal(tensor, fresh.policy.state_dict()[name]), name
    assert torch.equal(model.log_ent_coef, fresh.log_ent_coef)
    assert fresh.ent_coef_optimizer.state_dict()["state"].keys() == model.ent_coef_optimizer.state_dict()[
        "state"].keys() != set()
    assert (fresh.num_timesteps, fresh._n_updates, fresh._episode_num) == (
        model.num_timesteps, model._n_updates, model._episode_num)
    assert np.array_equal(np.random.get_state()[1], np_state[1]) and torch.equal(torch.get_rng_state(),
                                                                                 torch_state)
    got = fresh.replay_buffer
    assert (got.pos, got.full) == (440, False)
    for k in buf.observations:
        assert np.array_equal(got.observations[k][:440], buf.observations[k][:440])
        assert np.array_equal(got.next_observations[k][:440], buf.next_observations[k][:440])
    assert np.array_equal(got.actions[:440], buf.actions[:440])
    # the episode in progress ends at the checkpoint: each stored step is in a sampleable episode
    assert (got.ep_length[:440] > 0).all() and got._current_ep_start[0] == 440
    assert got.dones[439, 0] == 1 and got.timeouts[439, 0] == 1
    fresh.learn(total_timesteps=100, reset_num_timesteps=False, progress_bar=False)  # it goes on
    assert fresh.num_timesteps == 540 and fresh.replay_buffer.pos == 540


def test_other_settings_start_again_and_code_is_refused(tmp_path):
    model = tqc()
    model.learn(total_timesteps=150, progress_bar=False)
    file = tmp_path / "sb3_checkpoint.pt"
    save_sb3(file, model, {"steps": 150}, {"env_steps": 150})
    assert resume_sb3(file, tqc(), {"steps": 300}) is None
    assert resume_sb3(tmp_path / "none.pt", tqc(), {"steps": 150}) is None
    from stable_baselines3 import TD3

    td3 = TD3("MultiInputPolicy", make_adapter("coe_mj/ContinuousGrid-v0").make_env(), seed=3, device="cpu",
              buffer_size=2000, policy_kwargs={"net_arch": [16, 16]})
    with pytest.raises(ConfigError, match=r"variables \['log_ent_coef'\]; this TD3 saves .* and \[\]"):
        resume_sb3(file, td3, {"steps": 150})  # TQC's entropy coefficient has nowhere to go

    class Boom:
        def __reduce__(self):
            return (os.system, ("echo pwned > " + str(tmp_path / "pwned"),))

    buf = io.BytesIO()
    torch.save({"format": 2, "settings": Boom()}, buf)
    file.write_bytes(buf.getvalue())
    with pytest.raises(ConfigError, match="refused, nothing of it was run"):
        resume_sb3(file, tqc(), {"steps": 150})
    assert not (tmp_path / "pwned").exists()

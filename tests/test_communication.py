"""The opt-in communication channel (cable_comanip_env.envs.communication): what each robot
receives and when, its spaces and layouts, the learners trained on it, and the flag that says a
policy trained with it is not communication-less."""

from __future__ import annotations

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.envs.communication import MAX_DELAY, Channel, ObservationSharing
from cable_comanip_env.learning.hyperparams import entry_from_dict
from cable_comanip_env.learning.learner_envs import learner_spaces, make_vec_env
from cable_comanip_env.learning.policies import load_run
from cable_comanip_env.learning.train import train
from cable_comanip_env.tools.compare import learned_contender

SHORT = {"time_limit": 0.6}


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_each_robot_receives_the_others_observation_delay_steps_late(delay):
    shared = ObservationSharing(cable_comanip_env.parallel_env(), delay)
    plain = cable_comanip_env.parallel_env()
    controller = AdmittancePolicy(plain)
    got, _ = shared.reset(seed=3)
    observations, _ = plain.reset(seed=3)
    sent = [observations]
    for step in range(8):
        for agent, other in (("master", "slave"), ("slave", "master")):
            own = got[agent][:observations[agent].size]
            np.testing.assert_array_equal(own, observations[agent])
            received = got[agent][observations[agent].size:]
            late = sent[-1 - delay][other] if len(sent) > delay else np.zeros_like(observations[other])
            np.testing.assert_array_equal(received, late, err_msg=f"step {step} {agent}")
        actions = controller.act(observations)
        got, *_ = shared.step(actions)
        observations, *_ = plain.step(actions)
        sent.append(observations)


def test_spaces_and_layouts_name_the_partners_blocks():
    env = ObservationSharing(cable_comanip_env.parallel_env(), 2)
    local = cable_comanip_env.parallel_env()
    for agent, other in (("master", "slave"), ("slave", "master")):
        space = env.observation_space(agent)
        assert space.shape == (33,) and space.dtype == np.float32
        layout = env.observation_layout(agent)
        own = local.observation_layout(agent)
        assert all(layout[name] == part for name, part in own.items())
        offset = local.observation_space(agent).shape[0]
        for name, part in local.observation_layout(other).items():
            assert layout[f"{other}.{name}"] == slice(offset + part.start, offset + part.stop)
        np.testing.assert_array_equal(space.low[offset:], local.observation_space(other).low)
    observations, _ = env.reset(seed=0)
    assert all(env.observation_space(a).contains(observations[a]) for a in observations)


def test_a_new_episode_starts_the_channel_empty():
    env = ObservationSharing(cable_comanip_env.parallel_env(time_limit=0.1), 2)
    env.reset(seed=1)
    while env.agents:
        env.step({a: np.zeros(3) for a in env.agents})
    observations, _ = env.reset(seed=2)
    assert not observations["master"][18:].any() and not observations["slave"][15:].any()


@pytest.mark.parametrize("delay", [-1, MAX_DELAY + 1, 1.5, "2", True, None])
def test_bad_delays_are_refused(delay):
    with pytest.raises(ValueError, match="delay"):
        ObservationSharing(cable_comanip_env.parallel_env(), delay)
    with pytest.raises(ValueError, match="delay"):
        Channel(["master", "slave"], {"master": 18, "slave": 15}, delay)


def test_the_channel_needs_local_observations():
    with pytest.raises(ValueError, match="local observations"):
        ObservationSharing(cable_comanip_env.parallel_env(observation_format="shared"), 0)


def _entry(kind, delay, **extra):
    return entry_from_dict("ppo", kind, {"n_envs": 1, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                         "communication_delay": delay, "policy_kwargs": {"net_arch": [16]},
                                         "normalize": {"norm_obs": True, "norm_reward": False}, **extra})


def test_entries_take_a_delay_but_not_for_the_oracle():
    assert _entry("shared", 2).communication_delay == 2
    assert entry_from_dict("ppo", "shared", _entry("shared", 2).to_dict()).communication_delay == 2
    assert "communication_delay" not in entry_from_dict("ppo", "shared", {}).to_dict()
    with pytest.raises(ConfigError, match="centralized"):
        _entry("centralized", 0)
    with pytest.raises(ConfigError, match="delay"):
        _entry("shared", -3)


def test_the_channel_runs_on_single_envs():
    with pytest.raises(ConfigError, match="single envs"):
        make_vec_env(_entry("shared", 1), overrides=SHORT, vec_env="batched")
    vec_env, _ = make_vec_env(_entry("shared", 1, n_envs=16), overrides=SHORT)  # auto: not batched
    assert vec_env.observation_space.shape == (35,) and vec_env.num_envs == 32
    vec_env.close()
    assert learner_spaces("slave-only", communication_delay=0)[0].shape == (33,)


@pytest.mark.parametrize("kind", ["slave-only", "shared", "residual-shared"])
def test_a_policy_trained_on_the_channel_acts_as_the_model_did(tmp_path, kind):
    """Train briefly with the channel, reload, replay the model on the training vec env: the
    reloaded policy on the plain parallel env (which builds the channel itself) acts the same."""
    entry = _entry(kind, 2)
    result = train(kind, out=tmp_path / "run", timesteps=128, seed=2, overrides=SHORT, hyperparams=entry,
                   progress=False, eval_freq=0, log=lambda line: None)
    run = load_run(result.run_dir)
    assert run.policy.communication_delay == 2
    flags = learned_contender(run).flags
    assert flags is not None and not flags.communication_less
    vec_env, normalizer = make_vec_env(entry, overrides=SHORT, seed=10_000)
    stats = run.policy.normalizer
    normalizer.obs_rms.mean, normalizer.obs_rms.var = stats.obs_mean.copy(), stats.obs_var.copy()
    normalizer.training = False
    env = cable_comanip_env.parallel_env(**SHORT)
    observations, _ = env.reset(seed=10_000)
    act = run.policy.for_env(env)
    stacked = vec_env.reset()
    agents = ["master", "slave"] if "shared" in kind else ["slave"]
    controller = AdmittancePolicy(env)
    for step in range(25):  # the two envs stay in step only if every action agrees
        raw, _ = result.model.predict(stacked, deterministic=True)
        expected = raw
        if kind == "residual-shared":  # the model's actions are the corrections
            expected = np.stack([np.clip(controller(a, observations[a]).astype(np.float64)
                                         + 0.3 * np.clip(raw[i].astype(np.float64), -1.0, 1.0), -1.0, 1.0)
                                 for i, a in enumerate(agents)])
        actions = act(observations)
        for slot, agent in enumerate(agents):
            np.testing.assert_array_equal(actions[agent], expected[slot], err_msg=f"step {step} {agent}")
        stacked, _, dones, _ = vec_env.step(raw)
        observations, *_ = env.step(actions)
        assert not dones.any()
    vec_env.close()

"""History-stacked policies (``frame_stack`` in a hyperparameter entry): SB3's VecFrameStack in
training, cable_comanip_env.learning.policies.ObservationHistory at execution, the same stacks and
the same actions; each robot's history is its own."""

from __future__ import annotations

import numpy as np
import pytest

from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.learning.hyperparams import MAX_FRAME_STACK, entry_from_dict
from cable_comanip_env.learning.learner_envs import learner_spaces, make_vec_env
from cable_comanip_env.learning.policies import LearnedPolicy, ObservationHistory, load_run
from cable_comanip_env.learning.train import train

SHORT = {"time_limit": 0.6}


def _entry(kind, frames, normalize=False, **extra):
    return entry_from_dict("ppo", kind, {"n_envs": 1, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                         "frame_stack": frames, "normalize": normalize,
                                         "policy_kwargs": {"net_arch": [16]}, **extra})


@pytest.mark.parametrize("value", [0, MAX_FRAME_STACK + 1, 2.5, "4", True])
def test_bad_frame_stacks_are_refused(value):
    with pytest.raises(ValueError, match="frame_stack"):
        entry_from_dict("ppo", "slave-only", {"frame_stack": value})


def test_an_entry_with_a_history_round_trips():
    entry = _entry("shared", 4)
    assert entry.frame_stack == 4 and entry_from_dict("ppo", "shared", entry.to_dict()).frame_stack == 4
    assert "frame_stack" not in _entry("shared", 1).to_dict()


@pytest.mark.parametrize("kind, size", [("slave-only", 15), ("master-only", 18), ("shared", 20),
                                        ("centralized", 39), ("residual-shared", 20)])
def test_the_stacked_spaces_are_the_vec_envs(kind, size):
    vec_env, _ = make_vec_env(_entry(kind, 3), overrides=SHORT, seed=0, vec_env="dummy")
    observation_space, _ = learner_spaces(kind, frame_stack=3)
    assert vec_env.observation_space.shape == observation_space.shape == (3 * size,)
    np.testing.assert_array_equal(vec_env.observation_space.low, observation_space.low)
    assert vec_env.reset().shape == (vec_env.num_envs, 3 * size)
    vec_env.close()


def test_the_history_equals_vec_frame_stack_through_episodes():
    """The slave-only learner's stacked observations, from SB3's VecFrameStack and from the history
    of the parallel env's slave observations (a new history per episode)."""
    frames = 3
    vec_env, _ = make_vec_env(_entry("slave-only", frames), overrides=SHORT, seed=5, vec_env="dummy")
    env = CableComanipEnv(**SHORT)
    from baselines import AdmittancePolicy

    master = AdmittancePolicy(env).agents["master"]
    observations, _ = env.reset(seed=5)
    history = ObservationHistory(frames)
    stacked = vec_env.reset()
    np.testing.assert_array_equal(stacked[0], history.push(observations["slave"][None])[0])
    rng = np.random.default_rng(0)
    episodes = 0
    for step in range(70):  # 30 steps an episode: through two resets
        action = rng.uniform(-0.2, 0.2, 3).astype(np.float32)
        stacked, _, dones, infos = vec_env.step(action[None])
        observations, *_ = env.step({"slave": action, "master": master(observations["master"])})
        if dones[0]:
            episodes += 1
            np.testing.assert_array_equal(infos[0]["terminal_observation"],
                                          history.push(observations["slave"][None])[0])
            observations, _ = env.reset()
            history = ObservationHistory(frames)
        np.testing.assert_array_equal(stacked[0], history.push(observations["slave"][None])[0], err_msg=f"{step}")
    assert episodes == 2
    vec_env.close()


@pytest.mark.parametrize("kind", ["slave-only", "shared"])
def test_a_trained_history_policy_acts_as_the_model_did_in_training(tmp_path, kind):
    """Train briefly with frame_stack 3, reload the run, and replay the model on SB3's stacked vec env:
    the reloaded policy on the parallel env takes the same actions."""
    entry = _entry(kind, 3, normalize={"norm_obs": True, "norm_reward": False})
    result = train(kind, out=tmp_path / "run", timesteps=128, seed=2, overrides=SHORT, hyperparams=entry,
                   progress=False, eval_freq=0, log=lambda line: None)
    run = load_run(result.run_dir)
    assert run.policy.frame_stack == 3
    vec_env, normalizer = make_vec_env(entry, overrides=SHORT, seed=10_000, vec_env="dummy")
    assert normalizer is not None
    stats = run.policy.normalizer
    normalizer.obs_rms.mean, normalizer.obs_rms.var = stats.obs_mean.copy(), stats.obs_var.copy()
    normalizer.training = False
    env = CableComanipEnv(**SHORT)
    observations, _ = env.reset(seed=10_000)
    act = run.policy.for_env(env)
    stacked = vec_env.reset()
    model = result.model
    for step in range(25):
        expected, _ = model.predict(stacked, deterministic=True)
        actions = act(observations)
        agents = ["master", "slave"] if kind == "shared" else ["slave"]
        for slot, agent in enumerate(agents):
            np.testing.assert_array_equal(actions[agent], expected[slot], err_msg=f"step {step} {agent}")
        stacked, _, dones, _ = vec_env.step(np.stack([actions[a] for a in agents]))
        observations, *_ = env.step(actions)
        assert not dones.any()
    vec_env.close()


def test_a_policy_checks_the_stacked_shape():
    class Model:
        from gymnasium import spaces
        observation_space = spaces.Box(-1.0, 1.0, (30,), np.float32)

    env = CableComanipEnv()
    with pytest.raises(ValueError, match="shape"):
        LearnedPolicy(Model(), "slave-only", frame_stack=3).for_env(env)  # 3 x 15 = 45, not 30
    LearnedPolicy(Model(), "slave-only", frame_stack=2).for_env(env)  # 2 x 15 = 30

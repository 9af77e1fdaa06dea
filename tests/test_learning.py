"""Learning with SB3: hyperparameter files, the shared learner's vector env, trained policies.

The end-to-end ``cable-comanip train`` / ``compare`` runs are in ``test_train_cli.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import cable_comanip_env  # noqa: E402
from cable_comanip_env.learning.hyperparams import ENV_KINDS, REWARD_KEYS, entry_from_dict, load_hyperparams  # noqa: E402
from cable_comanip_env.learning.policies import LearnedPolicy  # noqa: E402
from cable_comanip_env.learning.shared import SharedPolicyVecEnv, shared_observation  # noqa: E402
from cable_comanip_env.learning.train import make_parallel_env, make_vec_env  # noqa: E402
from cable_comanip_env.core.params import AGENTS, ConfigError  # noqa: E402


# ---------------------------------------------------------------------------- hyperparameters
@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("env_kind", ENV_KINDS)
def test_shipped_hyperparameters_load(algo, env_kind):
    hyperparams = load_hyperparams(algo, env_kind)
    assert hyperparams.n_timesteps > 0 and hyperparams.n_envs > 0
    assert 0 < hyperparams.gamma <= 1
    assert set(hyperparams.reward) <= set(REWARD_KEYS)
    # The entry round-trips through what a run writes to train.yaml.
    again = entry_from_dict(algo, env_kind, hyperparams.to_dict())
    assert again.to_dict() == hyperparams.to_dict()


@pytest.mark.parametrize("entry, message", [
    ({"n_step": 128}, "unknown key 'n_step'; did you mean 'n_steps'"),
    ({"seed": 3}, "'seed' is set by `cable-comanip train`"),
    ({"n_envs": 0}, "n_envs=0 must be >= 1"),
    ({"n_timesteps": 1.5}, "whole number"),
    ({"normalize": "yes"}, "normalize must be"),
    ({"policy_kwargs": {"activation_fn": "sigmoid"}}, "activation_fn"),
    ({"reward": {"potential_shapng": {}}}, "'potential_shapng'; did you mean 'potential_shaping'"),
    ({"reward": {"potential_shaping": {"gamma": 0.9}}}, "algorithm's gamma"),
    ({"gamma": 1.5}, r"gamma=1.5 must be in \(0, 1\]"),
    ({"eval": {"every": 10}}, "unknown eval key"),
])
def test_bad_hyperparameters_are_refused_with_the_key_named(entry, message):
    with pytest.raises(ConfigError, match=message):
        entry_from_dict("ppo", "slave-only", entry)


def test_unknown_learner_and_algo():
    with pytest.raises(ConfigError, match="unknown learner"):
        load_hyperparams("ppo", "slave")
    with pytest.raises(ConfigError, match="unknown algo"):
        load_hyperparams("dqn", "slave-only")


# ---------------------------------------------------------------------------- shared learner
def test_shared_observation_pads_and_tags():
    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=0)
    size = env.observation_space("master").shape[0]
    master = shared_observation(observations["master"], "master", size)
    slave = shared_observation(observations["slave"], "slave", size)
    assert master.shape == slave.shape == (size + 2,)
    np.testing.assert_array_equal(master[:size], observations["master"])
    np.testing.assert_array_equal(slave[:15], observations["slave"])
    np.testing.assert_array_equal(slave[15:size], 0.0)
    np.testing.assert_array_equal(master[size:], [1.0, 0.0])
    np.testing.assert_array_equal(slave[size:], [0.0, 1.0])


def test_shared_vec_env_matches_the_parallel_env_step_for_step():
    """Slots (2i, 2i+1) are copy i's master and slave, fed only their own observations; the
    vector env auto-resets with terminal_observation and TimeLimit.truncated."""
    make = lambda: cable_comanip_env.parallel_env(time_limit=0.2)  # noqa: E731
    vec = SharedPolicyVecEnv([make, make])
    reference = [make(), make()]
    vec.seed(7)
    obs = vec.reset()
    size = 18
    for i, env in enumerate(reference):
        observations, _ = env.reset(seed=7 + 2 * i)
        for k, agent in enumerate(AGENTS):
            np.testing.assert_array_equal(obs[2 * i + k], shared_observation(observations[agent], agent, size))
    assert vec.observation_space.contains(obs[0]) and vec.num_envs == 4
    rng = np.random.default_rng(0)
    for step in range(1, 11):
        actions = rng.uniform(-0.05, 0.05, (4, 3)).astype(np.float32)
        obs, rewards, dones, infos = vec.step(actions)
        for i, env in enumerate(reference):
            observations, ref_rewards, _, truncations, ref_infos = env.step(
                {agent: actions[2 * i + k] for k, agent in enumerate(AGENTS)})
            for k, agent in enumerate(AGENTS):
                slot = 2 * i + k
                assert rewards[slot] == np.float32(ref_rewards[agent])
                assert infos[slot]["cable_tension"] == ref_infos[agent]["cable_tension"]
                expected = shared_observation(observations[agent], agent, size)
                if step < 10:
                    np.testing.assert_array_equal(obs[slot], expected)
                    assert not dones[slot]
                else:  # time limit: done, truncated, the last observation kept, a fresh start returned
                    assert dones[slot] and infos[slot]["TimeLimit.truncated"]
                    np.testing.assert_array_equal(infos[slot]["terminal_observation"], expected)
                    assert not np.array_equal(obs[slot], expected)
    assert vec.get_attr("max_episode_steps") == [10] * 4
    vec.close()


def test_sb3_seed_and_learn_work_on_the_shared_vec_env():
    """PPO(seed=...) seeds it (SuperSuit's vector env fails there); two runs agree exactly."""
    from stable_baselines3 import PPO

    def run():
        vec, _ = make_vec_env(load_hyperparams("ppo", "shared"), overrides={"time_limit": 1.0}, seed=3, n_envs=1)
        model = PPO("MlpPolicy", vec, seed=3, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
        model.learn(128)
        return model.policy.state_dict()["action_net.weight"].numpy().copy()

    np.testing.assert_array_equal(run(), run())


# ---------------------------------------------------------------------------- learned policies
class _Echo:
    """A stand-in model: predict returns the first 3 (normalised) observation values."""

    def __init__(self, size):
        from gymnasium import spaces

        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.seen = []

    def predict(self, batch, deterministic=True):
        assert deterministic
        self.seen.append(batch.copy())
        return np.clip(batch[:, :3], -1, 1), None


def test_learned_policy_feeds_each_kind_what_it_was_trained_on():
    from baselines import AdmittancePolicy

    env = cable_comanip_env.parallel_env()
    observations, _ = env.reset(seed=1)
    baseline = AdmittancePolicy(env).act(observations)

    slave_model = _Echo(15)
    actions = LearnedPolicy(slave_model, "slave-only").for_env(env)(observations)
    np.testing.assert_array_equal(slave_model.seen[0][0], observations["slave"])
    np.testing.assert_array_equal(actions["master"], baseline["master"])
    np.testing.assert_array_equal(actions["slave"], np.clip(observations["slave"][:3], -1, 1))

    shared_model = _Echo(20)
    LearnedPolicy(shared_model, "shared").for_env(env)(observations)
    np.testing.assert_array_equal(shared_model.seen[0][1], shared_observation(observations["slave"], "slave", 18))

    central_model = _Echo(39)
    LearnedPolicy(central_model, "centralized").for_env(env)(observations)
    np.testing.assert_allclose(central_model.seen[0][0], env.state())

    with pytest.raises(ValueError, match="shape"):
        LearnedPolicy(_Echo(18), "slave-only").for_env(env)
    with pytest.raises(ConfigError, match="unknown learner"):
        LearnedPolicy(_Echo(15), "slave")


def test_reward_wrappers_from_a_hyperparameter_entry_keep_the_metrics():
    reward = load_hyperparams("ppo", "slave-only").reward
    wrapped = make_parallel_env(reward=reward, gamma=0.99)
    plain = cable_comanip_env.parallel_env()
    actions = {a: np.full(3, 0.02, np.float32) for a in AGENTS}
    wrapped.reset(seed=5)
    plain.reset(seed=5)
    for _ in range(20):
        _, rewards, _, _, infos = wrapped.step(actions)
        _, _, _, _, plain_infos = plain.step(actions)
        for agent in AGENTS:
            assert infos[agent]["load_position_error"] == plain_infos[agent]["load_position_error"]
            assert rewards[agent] == sum(infos[agent]["reward_components"].values())
            assert set(infos[agent]["reward_components"]) >= {"position", "shaping", "termination_penalty"}

"""The mappo learner (centralized training, decentralized execution): its entry, its vector envs
(every slot's observation followed by its copy's state(), the final state in terminal observations,
batched equal to the loop), the centralized-critic policy (the actor reads the local part only, the
critic the state too), execution from local observations only, and a tiny run saved and reloaded.

The parametrized tests over every learner kind (test_batched_vec_env.py, test_learning.py) cover
mappo and residual-mappo too."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.shared_observations import critic_state
from cable_comanip_env.learning.centralized_critic import CentralizedCriticPolicy, SplitMlpExtractor
from cable_comanip_env.learning.hyperparams import entry_from_dict, load_hyperparams
from cable_comanip_env.learning.learner_envs import learner_policy, learner_spaces, make_vec_env
from cable_comanip_env.learning.policies import LearnedPolicy, load_run
from cable_comanip_env.learning.shared import SharedPolicyVecEnv, shared_observation
from cable_comanip_env.learning.train import train
from cable_comanip_env.tools.compare import learner_flags

# The tests share a costly module-scoped fixture (the tiny MAPPO run): one xdist worker runs
# them all, so it is built once per suite, not once per worker (pyproject's --dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_mappo")

ACTOR = 20  # the shared learner's observation: 18 padded local numbers + the agent id
STATE = 39


def _entry(kind="mappo", **extra):
    return entry_from_dict("ppo", kind, {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                                         "normalize": False, "policy_kwargs": {"net_arch": [16, 16]}, **extra})


# ---------------------------------------------------------------------------- the entry and spaces
def test_the_shipped_entry_and_the_spaces():
    entry = load_hyperparams("ppo", "mappo")
    shared = load_hyperparams("ppo", "shared")
    # everything but the budget is the shared learner's: a comparison isolates the critic
    assert {**entry.to_dict(), "n_timesteps": 0} == {**shared.to_dict(), "n_timesteps": 0}
    observation_space, action_space = learner_spaces("mappo")
    actor_space, shared_actions = learner_spaces("shared")
    state_space = CableComanipEnv().state_space
    assert observation_space.shape == (ACTOR + STATE,) and actor_space.shape == (ACTOR,)
    assert action_space == shared_actions
    np.testing.assert_array_equal(observation_space.low, np.concatenate([actor_space.low, state_space.low]))
    np.testing.assert_array_equal(observation_space.high, np.concatenate([actor_space.high, state_space.high]))
    policy, kwargs = learner_policy(entry)
    assert policy is CentralizedCriticPolicy and kwargs["actor_dim"] == ACTOR
    assert learner_policy(shared)[0] == "MlpPolicy" and "actor_dim" not in learner_policy(shared)[1]
    # the slave that knows its target still pads to 18: the actor's input does not change size
    assert learner_policy(entry, load_config("paper_regulation", slave_knows_target_position=True))[1][
        "actor_dim"] == ACTOR


@pytest.mark.parametrize("algo, entry, message", [
    ("sac", {}, "PPO only"),
    ("ppo", {"frame_stack": 2}, "frame_stack is not supported"),
    ("ppo", {"communication_delay": 0}, "communication_delay is not supported"),
    ("ppo", {"policy": "CnnPolicy"}, "policy='CnnPolicy'"),
])
@pytest.mark.parametrize("kind", ["mappo", "residual-mappo"])
def test_what_mappo_cannot_take_is_refused(algo, entry, message, kind):
    with pytest.raises(ConfigError, match=message):
        entry_from_dict(algo, kind, entry)


def test_the_flags_say_communication_less_without_the_baseline():
    flags = learner_flags("mappo")
    assert flags.communication_less and not flags.uses_baseline and flags.baseline_role == "none"
    residual = learner_flags("residual-mappo")
    assert residual.communication_less and residual.uses_baseline and residual.baseline_role == "residual"


# ---------------------------------------------------------------------------- the vector envs
def test_the_loop_vec_env_appends_the_state_and_the_final_state_on_episode_ends():
    """One copy against a parallel env stepped alongside: each slot is shared_observation + the
    clipped state(); a done slot's terminal_observation has the episode's LAST state, the returned
    observation the new episode's first."""
    overrides = {"time_limit": 0.3}
    vec = SharedPolicyVecEnv([lambda: CableComanipEnv(**overrides)], with_state=True)
    reference = CableComanipEnv(**overrides)
    space = reference.state_space
    try:
        assert vec.observation_space.shape == (ACTOR + STATE,)
        vec.seed(4)
        observations = vec.reset()
        local, _ = reference.reset(seed=4)

        def expected(local_observations):
            state = critic_state(reference.state(), space)
            return np.stack([np.concatenate([shared_observation(local_observations[a], a, 18), state])
                             for a in AGENTS])

        np.testing.assert_array_equal(observations, expected(local))
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(40):
            actions = rng.uniform(-0.3, 0.3, (2, 3)).astype(np.float32)
            observations, _, dones, infos = vec.step(actions)
            local, _, terminated, truncated, _ = reference.step({a: actions[k] for k, a in enumerate(AGENTS)})
            if dones[0]:
                ends += 1
                last = expected(local)
                for k in range(2):
                    np.testing.assert_array_equal(infos[k]["terminal_observation"], last[k])
                local, _ = reference.reset()
                first = expected(local)
                assert not np.array_equal(first[:, ACTOR:], last[:, ACTOR:])  # the reset state differs
            np.testing.assert_array_equal(observations, expected(local))
        assert ends >= 2
    finally:
        vec.close()
        reference.close()


@pytest.mark.parametrize("kind", ["mappo", "residual-mappo"])
def test_the_batched_vec_env_equals_the_loop_slot_for_slot(kind):
    """Through truncations and terminations (a biased action breaks cables), terminal observations
    included, with the shipped reward."""
    hyperparams = _entry(kind, reward=load_hyperparams("ppo", kind).reward,
                         **({"residual_scale": 2.0} if kind.startswith("residual") else {}))
    overrides = {"time_limit": 0.6, "cables": {a: {"breaking_tension": 9.0} for a in AGENTS}}
    new, _ = make_vec_env(hyperparams, overrides=overrides, seed=6, vec_env="batched", num_threads=1)
    old, _ = make_vec_env(hyperparams, overrides=overrides, seed=6, vec_env="dummy")
    try:
        assert new.observation_space == old.observation_space and new.num_envs == old.num_envs == 4
        np.testing.assert_array_equal(new.reset(), old.reset())
        rng = np.random.default_rng(1)
        ends = {"terminal": 0, "truncated": 0}
        for t in range(160):  # small actions (truncations), then biased ones (terminations)
            bias = 0.0 if t < 80 else 0.8
            actions = np.clip(bias + 0.3 * rng.uniform(-1, 1, (4, 3)), -1, 1).astype(np.float32)
            got, want = new.step(actions), old.step(actions)
            np.testing.assert_array_equal(got[0], want[0], err_msg=f"step {t}")
            np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-6)
            np.testing.assert_array_equal(got[2], want[2])
            for a, b in zip(got[3], want[3]):
                assert ("terminal_observation" in a) == ("terminal_observation" in b)
                if "terminal_observation" in b:
                    np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                    assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
                    ends["truncated" if b["TimeLimit.truncated"] else "terminal"] += 1
        assert ends["terminal"] >= 2 and ends["truncated"] >= 2, ends
    finally:
        new.close()
        old.close()


# ---------------------------------------------------------------------------- the policy
def _policy(actor_dim=ACTOR, **kwargs):
    observation_space, action_space = learner_spaces("mappo")
    return CentralizedCriticPolicy(observation_space, action_space, lambda _: 1e-3, actor_dim=actor_dim,
                                   net_arch=[16, 16], **kwargs)


def test_the_actor_reads_the_local_part_only_and_the_critic_the_state_too():
    torch.manual_seed(0)
    policy = _policy()
    assert isinstance(policy.mlp_extractor, SplitMlpExtractor)
    assert policy.mlp_extractor.policy_net[0].in_features == ACTOR
    assert policy.mlp_extractor.value_net[0].in_features == ACTOR + STATE
    rng = np.random.default_rng(2)
    observations = rng.normal(size=(8, ACTOR + STATE)).astype(np.float32)
    other = observations.copy()
    other[:, ACTOR:] = rng.normal(scale=5.0, size=(8, STATE))  # another state, the same local part
    actions, _ = policy.predict(observations, deterministic=True)
    again, _ = policy.predict(other, deterministic=True)
    np.testing.assert_array_equal(actions, again)
    with torch.no_grad():
        values = policy.predict_values(torch.as_tensor(observations))
        other_values = policy.predict_values(torch.as_tensor(other))
        local = observations.copy()
        local[:, :ACTOR] += 1.0
        moved, _ = policy.predict(local, deterministic=True)
    assert not torch.allclose(values, other_values)  # the critic does use the state
    assert not np.array_equal(moved, actions)  # and the actor its own part
    # the gradient of the log-probability reaches no state input
    tensor = torch.as_tensor(observations, dtype=torch.float32).requires_grad_(True)
    _, log_prob, _ = policy.evaluate_actions(tensor, torch.as_tensor(actions + 0.1))  # off the mean
    log_prob.sum().backward()
    assert tensor.grad is not None and float(tensor.grad[:, ACTOR:].abs().max()) == 0.0
    assert float(tensor.grad[:, :ACTOR].abs().max()) > 0.0


@pytest.mark.parametrize("kwargs, message", [({"actor_dim": 0}, "actor_dim"), ({"actor_dim": 60}, "actor_dim"),
                                             ({"actor_dim": 2.5}, "actor_dim")])
def test_bad_actor_dims_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _policy(**kwargs)


def test_a_learned_features_extractor_is_refused():
    from stable_baselines3.common.torch_layers import NatureCNN

    with pytest.raises(ValueError, match="FlattenExtractor"):
        _policy(features_extractor_class=NatureCNN)


# ---------------------------------------------------------------------------- training, saving, executing
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("mappo") / "run"
    entry = entry_from_dict("ppo", "mappo", {**load_hyperparams("ppo", "mappo").to_dict(),
                                             "n_envs": 2, "n_steps": 256, "batch_size": 256, "n_epochs": 2})
    result = train("mappo", "ppo", out=out, timesteps=2048, seed=1, overrides={"time_limit": 2.0},
                   hyperparams=entry, progress=False, eval_freq=1024, eval_episodes=1, log=lambda line: None)
    return result


def test_a_tiny_run_reloads_as_the_trained_policy_and_acts_from_local_observations(tiny_run):
    model = tiny_run.model
    assert isinstance(model.policy, CentralizedCriticPolicy) and model.num_timesteps >= 2048
    run = load_run(tiny_run.run_dir)
    assert run.env_kind == "mappo" and isinstance(run.policy.model, CentralizedCriticPolicy)
    for name, tensor in model.policy.state_dict().items():
        torch.testing.assert_close(run.policy.model.state_dict()[name], tensor, rtol=0, atol=0)
    load_run(tiny_run.run_dir / "best")
    normalizer = model.get_vec_normalize_env()
    in_memory = LearnedPolicy(model, "mappo", normalizer)

    # The training input (local + the true state, normalised) gives the actions the loaded run
    # executes without any state (NaN in its place).
    env = CableComanipEnv(load_config(tiny_run.run_dir / "config.yaml"))
    observations, _ = env.reset(seed=10_000)
    act, loaded = in_memory.for_env(env), run.policy.for_env(env)
    steps = 0
    while env.agents and steps < 60:
        actions, again = act(observations), loaded(observations)
        state = critic_state(env.state(), env.state_space)
        full = np.stack([np.concatenate([shared_observation(observations[a], a, 18), state]) for a in AGENTS])
        trained, _ = model.predict(normalizer.normalize_obs(full), deterministic=True)
        for k, agent in enumerate(AGENTS):
            assert np.all(np.isfinite(actions[agent]))
            np.testing.assert_array_equal(again[agent], actions[agent])
            np.testing.assert_allclose(trained[k], actions[agent], rtol=0, atol=1e-6)
        observations, *_ = env.step(actions)
        steps += 1
    env.close()
    assert steps == 60


def test_an_actor_that_read_the_state_would_act_nan_at_execution():
    """The execution path feeds NaN for the state: a model that used it could not pass as decentralized."""

    class ReadsEverything:
        observation_space = learner_spaces("mappo")[0]

        def predict(self, batch, deterministic=True):
            return np.repeat(batch.sum(axis=1, keepdims=True), 3, axis=1), None

    env = CableComanipEnv()
    observations, _ = env.reset(seed=0)
    actions = LearnedPolicy(ReadsEverything(), "mappo").for_env(env)(observations)
    assert all(np.isnan(actions[a]).all() for a in AGENTS)
    env.close()


def test_a_mappo_model_on_an_env_of_another_layout_is_refused():
    class Model:
        observation_space = learner_spaces("shared")[0]  # 20: a shared model passed as mappo

        def predict(self, batch, deterministic=True):
            raise AssertionError("not reached")

    env = CableComanipEnv()
    with pytest.raises(ValueError, match="observations of shape"):
        LearnedPolicy(Model(), "mappo").for_env(env)
    env.close()

"""Residual actions (cable_comanip_env.envs.residual) and the residual learners: a zero correction
flies the baseline bit for bit, the correction stays within its bound and uses only the robot's
own observation, bad input changes nothing, and a trained residual run executes the composition
it was trained on."""

from __future__ import annotations

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.envs.residual import MAX_SCALE, BatchedResidualActions, ResidualActions
from cable_comanip_env.learning.hyperparams import (
    RESIDUAL_KINDS,
    SLOT_KINDS,
    base_kind,
    entry_from_dict,
    load_hyperparams,
    residual_agents,
)
from cable_comanip_env.learning.policies import LearnedPolicy
from cable_comanip_env.tools.compare import learner_flags
from identical import assert_identical


def _zeros(agents):
    return {a: np.zeros(3, np.float32) for a in agents}


@pytest.mark.parametrize("agents", [None, ("slave",), ("master",)])
def test_a_zero_correction_flies_the_baseline_bit_for_bit(agents):
    residual = ResidualActions(cable_comanip_env.parallel_env(time_limit=3.0), 0.3, agents)
    plain = cable_comanip_env.parallel_env(time_limit=3.0)
    controller = AdmittancePolicy(plain)
    first = residual.reset(seed=4)
    observations, _ = plain.reset(seed=4)
    assert_identical(first, (observations, _), "reset")
    steps = 0
    while plain.agents:
        scripted = controller.act(observations)
        actions = {a: (np.zeros(3, np.float32) if a in residual.residual_agents else scripted[a]) for a in scripted}
        got = residual.step(actions)
        want = plain.step(scripted)
        assert_identical(got, want, f"step {steps}")
        observations = want[0]
        steps += 1
    assert steps == 150 and residual.agents == []


def test_the_correction_is_bounded_and_uses_the_robots_own_observation():
    scale = 0.25
    env = ResidualActions(cable_comanip_env.parallel_env(), scale)
    controller = AdmittancePolicy(env.unwrapped)
    observations, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        learned = {a: rng.uniform(-3.0, 3.0, 3) for a in env.agents}  # beyond [-1, 1]: clipped first
        expected = {a: np.clip(controller(a, observations[a]).astype(np.float64)
                               + scale * np.clip(learned[a], -1.0, 1.0), -1.0, 1.0) for a in env.agents}
        observations, *_ = env.step(learned)
        ctrl = env.unwrapped.physics.data.ctrl  # the double integrator's ctrl is the command itself
        np.testing.assert_array_equal(ctrl, np.concatenate([expected["master"], expected["slave"]]))


def test_the_partner_of_a_single_residual_robot_passes_through():
    env = ResidualActions(cable_comanip_env.parallel_env(), 0.3, ("slave",))
    env.reset(seed=2)
    env.step({"master": np.array([0.5, -0.5, 0.25]), "slave": np.zeros(3)})
    np.testing.assert_array_equal(env.unwrapped.physics.data.ctrl[:3], [0.5, -0.5, 0.25])


@pytest.mark.parametrize("scale, agents, message", [
    (0.0, None, "scale"), (-0.1, None, "scale"), (MAX_SCALE + 0.1, None, "scale"), (True, None, "scale"),
    ("0.3", None, "scale"), (float("nan"), None, "scale"), (0.3, ("pilot",), "agents"), (0.3, (), "agents"),
    (0.3, ("slave", "slave"), "agents"),
])
def test_bad_settings_are_refused(scale, agents, message):
    with pytest.raises(ValueError, match=message):
        ResidualActions(cable_comanip_env.parallel_env(), scale, agents)
    with pytest.raises(ValueError, match=message):
        BatchedResidualActions(cable_comanip_env.batched_env(2), scale, agents)


def test_a_shared_observation_format_is_refused():
    with pytest.raises(ValueError, match="local observations"):
        ResidualActions(cable_comanip_env.parallel_env(observation_format="shared"), 0.3)
    with pytest.raises(ValueError, match="local observations"):
        BatchedResidualActions(cable_comanip_env.batched_env(2, observation_format="shared"), 0.3)


@pytest.mark.parametrize("bad, message", [
    (np.array([np.nan, 0.0, 0.0]), "not finite"), (np.zeros(4), "shape"), ("fast", "not numeric"),
    (np.array([1e400, 0.0, 0.0]), "not finite"),
])
def test_bad_actions_change_nothing(bad, message):
    env = ResidualActions(cable_comanip_env.parallel_env(), 0.3)
    env.reset(seed=3)
    env.step(_zeros(env.agents))
    before = (env.unwrapped.physics.data.qpos.copy(), env.unwrapped._steps, env.state())
    with pytest.raises(ValueError, match=message):
        env.step({"master": np.zeros(3), "slave": bad})
    after = (env.unwrapped.physics.data.qpos.copy(), env.unwrapped._steps, env.state())
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(RuntimeError, match="reset"):
        ResidualActions(cable_comanip_env.parallel_env(), 0.3).step(_zeros(env.agents))


def test_the_batched_wrapper_equals_single_wrappers_copy_by_copy():
    n = 3
    batched = BatchedResidualActions(cable_comanip_env.batched_env(n, time_limit=1.0), 0.5)
    singles = [ResidualActions(cable_comanip_env.parallel_env(time_limit=1.0, info_format="numeric"), 0.5)
               for _ in range(n)]
    observations, _ = batched.reset(seed=20)
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=20 + i)
        for agent in obs:
            np.testing.assert_array_equal(observations[agent][i], obs[agent])
    rng = np.random.default_rng(1)
    for step in range(60):  # through the time limit: autoresets keep the copies in step
        learned = {a: rng.uniform(-1.0, 1.0, (n, 3)) for a in batched.possible_agents}
        observations, rewards, terminations, truncations, infos = batched.step(learned)
        for i, env in enumerate(singles):
            obs, reward, _, _, _ = env.step({a: learned[a][i] for a in learned})
            if not env.agents:
                obs, _ = env.reset()
            for agent in obs:
                np.testing.assert_array_equal(observations[agent][i], obs[agent], err_msg=f"step {step} copy {i}")
                assert rewards[agent][i] == pytest.approx(reward[agent], abs=1e-10)
    assert batched.num_envs == n and batched.observation_space("slave") == singles[0].observation_space("slave")


# ---------------------------------------------------------------------------------- learners
@pytest.mark.parametrize("kind", RESIDUAL_KINDS)
def test_residual_learners_are_entries_flags_and_compositions(kind):
    hyperparams = load_hyperparams("ppo", kind)
    assert hyperparams.residual_scale == 0.3 and hyperparams.to_dict()["residual_scale"] == 0.3
    assert entry_from_dict("ppo", kind, hyperparams.to_dict()).to_dict() == hyperparams.to_dict()
    flags = learner_flags(kind)
    assert flags.communication_less and flags.uses_baseline and flags.baseline_role == "residual"
    agents = residual_agents(kind)
    assert agents == (("master", "slave") if base_kind(kind) in SLOT_KINDS else (base_kind(kind).split("-")[0],))


@pytest.mark.parametrize("entry, message", [
    ({"residual_scale": 0.0}, "scale"), ({"residual_scale": 5.0}, "scale"), ({"residual_scale": "big"}, "scale"),
])
def test_bad_residual_scales_are_refused(entry, message):
    with pytest.raises(ValueError, match=message):
        entry_from_dict("ppo", "residual-shared", entry)


def test_the_base_learners_take_no_residual_scale():
    with pytest.raises(ValueError, match="residual learners"):
        entry_from_dict("ppo", "shared", {"residual_scale": 0.3})


class _Constant:
    """A stand-in SB3 model: the same action for every observation."""

    def __init__(self, action, size):
        from gymnasium import spaces

        self.action = np.asarray(action, np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)

    def predict(self, batch, deterministic=True):
        return np.repeat(self.action[None], len(batch), axis=0), None


@pytest.mark.parametrize("kind", RESIDUAL_KINDS)
def test_a_residual_policy_executes_the_training_composition(kind):
    """The executed actions (compare, evaluate) are ResidualActions' composition of the model's."""
    env = cable_comanip_env.parallel_env()
    sizes = {"shared": 20, "mappo": 20 + 39}  # mappo: the training input, the actor's 20 then state()
    size = sizes.get(base_kind(kind)) or env.observation_space(base_kind(kind).split("-")[0]).shape[0]
    policy = LearnedPolicy(_Constant([0.5, -2.0, 0.1], size), kind, residual_scale=0.4)
    act = policy.for_env(env)
    wrapped = ResidualActions(cable_comanip_env.parallel_env(), 0.4, residual_agents(kind))
    observations, _ = env.reset(seed=7)
    wrapped.reset(seed=7)
    controller = AdmittancePolicy(env)
    for step in range(20):
        actions = act(observations)
        learned = {a: (np.array([0.5, -2.0, 0.1], np.float32) if a in residual_agents(kind)
                       else controller(a, observations[a])) for a in env.agents}
        got = env.step(actions)
        want = wrapped.step(learned)
        assert_identical(got, want, f"step {step}")
        observations = got[0]

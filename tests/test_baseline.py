"""The admittance baseline: eq. (3) from each robot's own observation, nothing else."""

import gc
import weakref

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env.core.params import AGENTS


def test_policy_needs_only_observations():
    """A policy built from the config alone, fed only recorded observations, acts exactly like
    the one built from the env; the env-built policy keeps no reference to the env."""
    env = cable_comanip_env.parallel_env()
    layouts = {agent: env.observation_layout(agent) for agent in AGENTS}
    from_env = AdmittancePolicy(env)
    detached = AdmittancePolicy(config=env.config, layouts=layouts)
    observations, _ = env.reset(seed=11)
    for _ in range(50):
        actions = from_env.act(observations)
        replay = detached.act({agent: obs.copy() for agent, obs in observations.items()})
        for agent in AGENTS:
            np.testing.assert_array_equal(actions[agent], replay[agent])
            np.testing.assert_array_equal(from_env(agent, observations[agent]), actions[agent])
        observations, *_ = env.step(actions)
    probe = weakref.ref(env)
    del env
    gc.collect()
    assert probe() is None


def test_policy_is_eq3():
    env = cable_comanip_env.parallel_env()
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=2)
    observations, *_ = env.step(policy.act(observations))
    for i, agent in enumerate(AGENTS):
        obs = observations[agent].astype(np.float64)
        layout = env.observation_layout(agent)
        gains = env.config.gains[i]
        u = np.linalg.solve(np.asarray(gains.inertia), -np.asarray(gains.damping) @ obs[layout["velocity"]]
                            - np.asarray(gains.stiffness) @ obs[layout["position"]] - obs[layout["cable_force"]]
                            + obs[layout["forcing_input"]])
        np.testing.assert_allclose(policy.agents[agent].acceleration(obs), u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(policy(agent, observations[agent]), u / env.config.robots[i].max_acceleration,
                                   rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("internal_force", [1.5, 0.0, -1.0])
def test_acceleration_limit_is_never_reached_in_the_paper_scenario(internal_force):
    """The documented 10 m/s^2 limit leaves the baseline unsaturated from every default start."""
    env = cable_comanip_env.parallel_env(internal_force=internal_force, time_limit=20.0)
    policy = AdmittancePolicy(env)
    peak = 0.0
    for seed in range(4):
        observations, _ = env.reset(seed=seed)
        while env.agents:
            actions = policy.act(observations)
            peak = max(peak, max(float(np.abs(a).max()) for a in actions.values()))
            observations, *_ = env.step(actions)
    assert policy.saturated == {"master": 0, "slave": 0}
    # Measured: at most 0.19 of the limit; the margin keeps noise and larger starts unsaturated.
    assert peak < 0.5


def test_unknown_agent_is_rejected():
    policy = AdmittancePolicy(cable_comanip_env.parallel_env())
    with pytest.raises(ValueError, match="unknown agent 'robot'"):
        policy("robot", np.zeros(18, np.float32))
    with pytest.raises(ValueError, match="needs an env"):
        AdmittancePolicy()

"""The admittance baseline's batched form: row for row what the one-observation call returns."""

import numpy as np
import pytest

import cable_comanip_env
from baselines import AdmittancePolicy
from baselines.admittance import AdmittanceAgent
from cable_comanip_env.core.params import AGENTS


def _recorded_observations(env, policy, seed, steps):
    """{agent: (steps, obs_dim)} observations of one baseline episode."""
    rows = {agent: [] for agent in AGENTS}
    observations, _ = env.reset(seed=seed)
    for _ in range(steps):
        for agent in AGENTS:
            rows[agent].append(observations[agent])
        observations, *_ = env.step(policy.act(observations))
    return {agent: np.stack(r) for agent, r in rows.items()}


@pytest.mark.parametrize("observation_format", ["local", "shared"])
def test_act_batch_equals_act_row_by_row(observation_format):
    env = cable_comanip_env.parallel_env(observation_format=observation_format)
    batch = _recorded_observations(env, AdmittancePolicy(env), seed=3, steps=200)
    policy = AdmittancePolicy(env)
    actions = policy.act_batch(batch)
    assert set(actions) == set(AGENTS)
    for agent in AGENTS:
        assert actions[agent].shape == (200, 3) and actions[agent].dtype == np.float32
        single = np.stack([policy(agent, row) for row in batch[agent]])
        np.testing.assert_array_equal(actions[agent], single)
        assert np.any(actions[agent] != 0.0)


#: Full (non-diagonal) symmetric gains of the master, positive definite.
FULL_GAINS = {"gains__master__inertia": [[2.0, 0.3, 0.0], [0.3, 1.5, 0.1], [0.0, 0.1, 1.0]],
              "gains__master__damping": [[1.0, 0.2, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 2.0]],
              "gains__master__stiffness": [[0.5, 0.1, 0.0], [0.1, 0.4, 0.0], [0.0, 0.0, 0.3]]}


def _large_observations(size, rows=500, seed=5):
    """float32 observations from 1e-3 to 30 in magnitude: many rows saturate, many do not."""
    rng = np.random.default_rng(seed)
    return (rng.normal(size=(rows, size)) * 10.0 ** rng.uniform(-3, 1.5, size=(rows, 1))).astype(np.float32)


def test_act_batch_equals_act_for_general_gains_and_saturated_rows():
    """Full gains and observations large enough to saturate: still bit-equal, and the saturation
    count is what the one-observation calls count."""
    env = cable_comanip_env.parallel_env(**FULL_GAINS)
    layout = env.observation_layout("master")
    agent = AdmittanceAgent(env.config, "master", layout)
    reference = AdmittanceAgent(env.config, "master", layout)
    observations = _large_observations(agent.observation_size)
    actions = agent.act_batch(observations)
    single = np.stack([reference(row) for row in observations])
    np.testing.assert_array_equal(actions, single)
    assert 0 < reference.saturated < 500
    assert agent.saturated == reference.saturated


@pytest.mark.parametrize("agent_name", AGENTS)
@pytest.mark.parametrize("gains", [{}, FULL_GAINS], ids=["diagonal", "full"])
def test_the_law_is_eq_3_in_matrix_form(agent_name, gains):
    """admittance_law gives NumPy's M_A^-1 ((-B_A v - K_A p) - f + pi) / u_max to 1e-15 relative, for
    diagonal and full gains, float32 and float64 observations alike, and counts the saturated rows."""
    env = cable_comanip_env.parallel_env(**gains)
    agent = AdmittanceAgent(env.config, agent_name, env.observation_layout(agent_name))
    observations = _large_observations(agent.observation_size, seed=8)
    p, v, f, pi = (observations[:, s].astype(np.float64) for s in agent.slices)
    inner = -v @ agent.damping.T - p @ agent.stiffness.T - f + pi
    expected = inner @ agent.inverse_inertia.T * agent.scale
    for rows in (observations, observations.astype(np.float64)):
        np.testing.assert_allclose(agent.acceleration_batch(rows) * agent.scale, expected, rtol=1e-14, atol=1e-14)
    saturated = int(np.count_nonzero(np.abs(expected).max(axis=1) > 1.0))
    assert 0 < saturated < len(observations)
    agent.act_batch(observations)
    assert agent.saturated == saturated
    assert agent(observations[0]).dtype == np.float32 and agent(observations[0]).shape == (3,)


def test_other_inputs_give_the_same_actions():
    env = cable_comanip_env.parallel_env()
    agent = AdmittanceAgent(env.config, "slave", env.observation_layout("slave"))
    row = _large_observations(agent.observation_size, rows=1)[0]
    for other in (row.tolist(), row.astype(np.float16)):
        expected = (agent.acceleration(other) * agent.scale).astype(np.float32)
        np.testing.assert_array_equal(agent(other), expected)


def test_act_batch_of_one_row_and_of_none():
    env = cable_comanip_env.parallel_env()
    policy = AdmittancePolicy(env)
    observations, _ = env.reset(seed=1)
    one = policy.act_batch({agent: obs[None, :] for agent, obs in observations.items()})
    for agent in AGENTS:
        np.testing.assert_array_equal(one[agent][0], policy(agent, observations[agent]))
    none = policy.act_batch({"slave": np.zeros((0, observations["slave"].shape[0]))})
    assert list(none) == ["slave"] and none["slave"].shape == (0, 3)


@pytest.mark.parametrize("bad", [np.zeros(18), np.zeros((4, 17)), np.zeros((2, 4, 18))])
def test_act_batch_refuses_bad_shapes_and_changes_nothing(bad):
    env = cable_comanip_env.parallel_env()
    policy = AdmittancePolicy(env)
    big = np.full((3, policy.agents["slave"].observation_size), 1e6)
    with pytest.raises(ValueError, match=r"master observations must be an \(n, 18\) array"):
        policy.act_batch({"slave": big, "master": bad})
    assert policy.saturated == {"master": 0, "slave": 0}


def test_act_batch_refuses_unknown_agents():
    policy = AdmittancePolicy(cable_comanip_env.parallel_env())
    with pytest.raises(ValueError, match="unknown agent 'pilot'"):
        policy.act_batch({"pilot": np.zeros((1, 18))})

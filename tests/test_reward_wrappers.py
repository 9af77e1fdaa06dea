"""The one reward system: the task's terms, the env's reward and the reward wrappers on the
parallel env and the real Gymnasium views (values by hand, the sum rule, shaping, errors)."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.test import parallel_api_test

import cable_comanip_env
from baselines import AdmittancePolicy
from cable_comanip_env import ConfigError
from cable_comanip_env.core.config import config_from_dict, config_to_dict, load_config
from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.reward_weights import RewardMode, RewardWeights
from cable_comanip_env.envs.reward_wrappers import (
    AliveBonusRule,
    RewardGymWrapper,
    RewardParallelWrapper,
    TerminationPenaltyRule,
    alive_bonus,
    potential_shaping,
    success_bonus,
    termination_penalty,
    weighted_terms,
)
from cable_comanip_env.envs.reward_wrappers import one_copy_step
from cable_comanip_env.envs.views import CentralizedView, MasterOnlyView, SlaveOnlyView
from cable_comanip_env.task import rewards
from cable_comanip_env.task.rewards import (
    REWARD_TERMS,
    TERM_NAMES,
    TERMS,
    action_rate,
    attitude_error,
    effort,
    position_error,
    reward_table,
    tension_band,
    weighted_components,
    weighted_reward,
)

TOL = 1e-12
REWARD_KEYS = ("reward_components", "reward_term_values")
WEIGHT_NAMES = ("position", "attitude", "effort", "action_rate", "tension_band", "storage")
ALL_WEIGHTS = dict(position=1.0, attitude=2.0, effort=0.5, action_rate=0.3, tension_band=0.7, storage=0.05)
# Two consecutive actions per agent, some components outside [-1, 1].
ACTIONS = [{"master": np.array([1.5, -0.2, 0.3], np.float32), "slave": np.array([0.1, 0.2, -0.3], np.float32)},
           {"master": np.array([0.0, 0.5, -2.0], np.float32), "slave": np.array([-0.4, 0.0, 0.2], np.float32)}]
VIEWS = {("slave",): SlaveOnlyView, ("master",): MasterOnlyView, ("master", "slave"): CentralizedView}


def view(controlled=("slave",), **overrides):
    """The real Gymnasium view whose learner commands `controlled` (the other robot: the baseline)."""
    return VIEWS[tuple(controlled)](**overrides)


def exact_start(env, offset=(0.1, -0.1, 0.05), rpy_offset=(0.0, 0.1, -0.1)):
    task = env.unwrapped.config.task
    return {"initial_state": {"load_position": np.add(task.target_position, offset).tolist(),
                              "load_rpy": np.add(task.target_rpy, rpy_offset).tolist()}}


def stack(env, gamma=0.99):
    env = weighted_terms(env, action_rate=0.1, tension_band=0.01, storage=0.02)
    return termination_penalty(success_bonus(potential_shaping(env, gamma)))


def sq(x):
    return float(np.dot(x, x))


def band(tension, low, high):
    return max(0.0, low - tension) ** 2 + max(0.0, tension - high) ** 2


def weighted_sum(terms):
    """-sum(w * term) with ALL_WEIGHTS, terms in the order of WEIGHT_NAMES."""
    return -sum(ALL_WEIGHTS[name] * value for name, value in zip(WEIGHT_NAMES, terms.values()))


def assert_sum_rule(reward, info):
    assert reward == sum(info["reward_components"].values())


def clipped(actions):
    """The env's clipped actions of both agents, (2, 3) lists of float64."""
    return [np.clip(actions[a].astype(np.float64), -1, 1).tolist() for a in ("master", "slave")]


# ----------------------------------------------------------------------------- the terms, by hand
def test_term_functions_by_hand():
    assert position_error([1.0, 2.0, 3.0], [1.0, 2.0, 5.0]) == 2.0
    assert position_error([0.0, 3.0, 0.0], [4.0, 0.0, 0.0]) == 5.0
    assert attitude_error([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]) == pytest.approx(math.pi / 2, abs=TOL)
    assert attitude_error([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]) == pytest.approx(math.pi, abs=TOL)
    assert attitude_error([1.0 + 1e-12, 0.0, 0.0], [1.0, 0.0, 0.0]) == 0.0  # rounding past 1 is clamped
    assert effort([[0.1, 0.2, 0.3]]) == pytest.approx(0.14, abs=TOL)
    assert effort([[1.0, 0.0, 0.0], [0.0, 0.5, -0.5]]) == pytest.approx((1.0 + 0.5) / 2, abs=TOL)
    assert effort(np.array([[1.0, 1.0, 1.0]], np.float32)) == 3.0 and isinstance(effort(np.ones((1, 3))), float)
    assert action_rate([[1.0, 0.0, 0.0]], None) == 0.0
    assert action_rate([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0], [0.0, 0.6, -0.8]]) == \
        pytest.approx((1.0 + 1.0) / 2, abs=TOL)
    bands = [(0.5, 20.0)] * 4
    assert tension_band([0.2, 0.5, 20.0, 23.0], bands) == pytest.approx((0.3 ** 2 + 0 + 0 + 3.0 ** 2) / 4, abs=TOL)
    assert tension_band([10.0], [(0.5, 20.0)]) == 0.0


def test_position_and_attitude_error_are_the_env_metrics():
    env = cable_comanip_env.parallel_env()
    env.reset(options=exact_start(env))
    _, _, _, _, infos = env.step(ACTIONS[0])
    physics = env.unwrapped.physics
    target = env.unwrapped.target
    assert infos["master"]["load_position_error"] > 0.05 and infos["master"]["load_attitude_error"] > 0.05
    assert position_error(physics.load_position(), target.load_position.tolist()) == pytest.approx(
        infos["master"]["load_position_error"], abs=TOL)
    assert attitude_error(physics.load_rotation()[:, 0], target.load_rotation[:, 0].tolist()) == pytest.approx(
        infos["master"]["load_attitude_error"], abs=TOL)


def test_the_table_names_every_term_once_with_its_weight():
    assert TERM_NAMES == ("position_error", "attitude_error", "effort", "action_rate", "tension_band", "storage")
    assert tuple(t.weight for t in TERMS) == WEIGHT_NAMES
    assert set(REWARD_TERMS) <= set(TERM_NAMES)
    table = reward_table(RewardWeights()).splitlines()
    assert len(table) == 2 + len(TERMS)
    assert table[2] == "| `position_error` | \\|p_L - p̄_L\\| | m | -1 |"
    assert table[4].startswith("| `effort` |") and table[4].endswith("| - | -0.01 |")
    assert table[6].endswith("| N² | 0 |") and "[0.5 N, half the breaking tension]" in table[6]
    custom = reward_table(RewardWeights(storage=0.25, tension_band_limits=(1.0, 7.5))).splitlines()
    assert custom[7].endswith("| J | -0.25 |") and "[1 N, 7.5 N]" in custom[6]


# ----------------------------------------------------------------------------- the env's reward
@pytest.mark.parametrize("mode", ["team", "individual"])
def test_the_env_reward_with_every_term_by_hand(mode):
    low, high = 3.9, 4.0
    env = cable_comanip_env.parallel_env(reward={**ALL_WEIGHTS, "mode": mode, "tension_band_limits": [low, high]})
    assert env.task.reported_terms == TERM_NAMES and env.task.zero_terms() == dict.fromkeys(TERM_NAMES, 0.0)
    _, infos = env.reset(options=exact_start(env))
    assert infos["master"]["reward_terms"]["effort"] == 0.0 == infos["master"]["reward_terms"]["action_rate"]
    previous = None
    for actions in ACTIONS:
        _, rewards, _, _, infos = env.step(actions)
        now = dict(zip(("master", "slave"), clipped(actions)))
        own = [{"position_error": infos[a]["load_position_error"], "attitude_error": infos[a]["load_attitude_error"],
                "effort": sq(now[a]), "action_rate": 0.0 if previous is None else sq(np.subtract(now[a], previous[a])),
                "tension_band": band(infos[a]["cable_tension"], low, high), "storage": infos[a]["storage"]}
               for a in ("master", "slave")]
        expected = own if mode == "individual" else [{k: (own[0][k] + own[1][k]) / 2 for k in TERM_NAMES}] * 2
        for agent, agent_expected in zip(("master", "slave"), expected):
            terms = infos[agent]["reward_terms"]
            assert terms.keys() == agent_expected.keys()
            for name in TERM_NAMES:
                assert terms[name] == pytest.approx(agent_expected[name], abs=TOL), name
            assert rewards[agent] == pytest.approx(weighted_sum(agent_expected), abs=TOL)
            assert rewards[agent] == weighted_reward(terms, env.config.reward)  # the same sum, exactly
            assert rewards[agent] == sum(weighted_components(terms, env.config.reward).values())
        previous = now
    assert min(infos[a]["reward_terms"]["action_rate"] for a in infos) > 0
    assert max(infos[a]["reward_terms"]["tension_band"] for a in infos) > 0
    assert (rewards["master"] == rewards["slave"]) == (mode == "team")


def test_the_action_rate_restarts_at_every_reset():
    env = cable_comanip_env.parallel_env(reward={"action_rate": 1.0, "mode": "individual"})
    for _ in range(2):
        env.reset(seed=0)
        actions = {"master": np.array([1.0, 0.0, 0.0], np.float32), "slave": np.zeros(3, np.float32)}
        assert env.step(actions)[4]["master"]["reward_terms"]["action_rate"] == 0.0
        actions["master"][0] = 0.0  # the caller reuses its buffer: the env kept a copy of the step before
        assert env.step(actions)[4]["master"]["reward_terms"]["action_rate"] == 1.0


def test_only_weighted_further_terms_are_reported():
    env = cable_comanip_env.parallel_env(reward={"storage": 0.5})
    assert env.task.reported_terms == REWARD_TERMS + ("storage",)
    _, infos = env.reset(options=exact_start(env))
    _, rewards, _, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.agents})
    terms = infos["master"]["reward_terms"]
    assert list(terms) == ["position_error", "attitude_error", "effort", "storage"] and terms["storage"] > 0
    assert rewards["master"] == -(terms["position_error"] + terms["attitude_error"] + 0.5 * terms["storage"])
    with pytest.raises(ValueError, match="reward term 'storage' .* is missing"):
        weighted_reward({"position_error": 0.1, "attitude_error": 0.2, "effort": 0.0}, env.config.reward)


def test_the_bands_are_checked_against_each_cable():
    config = load_config(cables__slave__breaking_tension=6.0, reward={"tension_band_limits": [3.0, None]})
    with pytest.raises(ConfigError, match=r"low=3\.0 N is not below the default high 3\.0 N .* slave cable"):
        cable_comanip_env.parallel_env(config)
    assert rewards.cable_bands(config, RewardWeights(tension_band_limits=(2.0, None))) == [(2.0, 20.0), (2.0, 3.0)]


# ----------------------------------------------------------------------------- weights in the config
def test_the_reward_section_declares_every_weight_once():
    weights = EnvConfig().reward
    assert (weights.position, weights.attitude, weights.effort) == (1.0, 1.0, 0.01)
    assert (weights.action_rate, weights.tension_band, weights.storage) == (0.0, 0.0, 0.0)
    assert weights.mode is RewardMode.TEAM and weights.tension_band_limits == (0.5, None)
    config = load_config(reward={"action_rate": 0.2, "tension_band_limits": [1.0, 9.0]}, storage=0.3)
    assert (config.reward.action_rate, config.reward.storage, config.reward.tension_band_limits) == (0.2, 0.3,
                                                                                                    (1.0, 9.0))
    for reward in (EnvConfig().reward, config.reward):
        tree = config_to_dict(EnvConfig(reward=reward))
        assert config_from_dict(tree).reward == reward


@pytest.mark.parametrize("reward, message", [
    ({"action_rate": -1.0}, r"reward\.action_rate=-1\.0 must be >= 0"),
    ({"storage": "lots"}, r"reward\.storage='lots' is not a number"),
    ({"tension_band": float("inf")}, r"reward\.tension_band=inf is not finite"),
    ({"tension_band_limits": [4.0, 2.0]}, r"reward\.tension_band_limits=\(4\.0, 2\.0\) needs high > low"),
    ({"tension_band_limits": "wide"}, r"reward\.tension_band_limits='wide' must be \(low, high\)"),
    ({"mode": "x" * 5000}, r"reward\.mode='xxxx"),
    ({"action_rat": 1.0}, r"reward\.action_rat.*did you mean 'action_rate'"),
])
def test_bad_reward_sections_name_the_key(reward, message):
    with pytest.raises(ConfigError, match=message) as error:
        cable_comanip_env.parallel_env(reward=reward)
    assert len(str(error.value)) < 200  # the value is quoted short


# ----------------------------------------------------------------------------- weighted terms, hand values
def test_weighted_terms_by_hand_individual():
    low, high = 3.9, 4.0
    env = weighted_terms(cable_comanip_env.parallel_env(), mode="individual", tension_band_limits=(low, high),
                         **ALL_WEIGHTS)
    _, infos = env.reset(options=exact_start(env))
    assert all(info["reward_components"] == {} for info in infos.values())
    previous = None
    band_seen = 0.0
    for actions in ACTIONS:
        _, rewards, _, _, infos = env.step(actions)
        for agent, info in infos.items():
            a = np.clip(actions[agent].astype(float), -1, 1)
            expected = {"position_error": info["load_position_error"],
                        "attitude_error": info["load_attitude_error"],
                        "effort": sq(a),
                        "action_rate": 0.0 if previous is None else sq(a - previous[agent]),
                        "tension_band": band(info["cable_tension"], low, high),
                        "storage": info["storage"]}
            band_seen += expected["tension_band"]
            values = info["reward_term_values"]
            assert values.keys() == expected.keys()
            for term, value in expected.items():
                assert values[term] == pytest.approx(value, abs=TOL), term
            components = info["reward_components"]
            assert tuple(components) == WEIGHT_NAMES
            for name, term in zip(WEIGHT_NAMES, expected):
                assert components[name] == pytest.approx(-ALL_WEIGHTS[name] * expected[term], abs=TOL)
            assert rewards[agent] == pytest.approx(weighted_sum(expected), abs=TOL)
            assert_sum_rule(rewards[agent], info)
        previous = {agent: np.clip(act.astype(float), -1, 1) for agent, act in actions.items()}
    assert infos["master"]["reward_term_values"]["action_rate"] > 0 and band_seen > 0
    assert rewards["master"] != rewards["slave"]  # individual: different efforts, tensions


def test_weighted_terms_are_the_env_rewards_terms():
    """The wrapper re-weighs the task's terms: the same values as an env built with those weights."""
    weights = RewardWeights(**ALL_WEIGHTS, mode="individual", tension_band_limits=(3.9, 4.0))
    env = weighted_terms(cable_comanip_env.parallel_env(), weights)
    weighted_env = cable_comanip_env.parallel_env(reward=config_to_dict(EnvConfig(reward=weights))["reward"])
    env.reset(options=exact_start(env))
    weighted_env.reset(options=exact_start(env))
    for actions in ACTIONS:
        _, rewards, _, _, infos = env.step(actions)
        _, expected_rewards, _, _, expected_infos = weighted_env.step(actions)
        for agent in ("master", "slave"):
            for name, value in expected_infos[agent]["reward_terms"].items():
                assert infos[agent]["reward_term_values"][name] == pytest.approx(value, rel=1e-14, abs=1e-15)
            assert rewards[agent] == pytest.approx(expected_rewards[agent], rel=1e-14, abs=1e-15)


def test_team_mode_is_the_mean_of_individual_terms():
    team = weighted_terms(cable_comanip_env.parallel_env(), mode="team", **ALL_WEIGHTS)
    individual = weighted_terms(cable_comanip_env.parallel_env(), mode="individual", **ALL_WEIGHTS)
    for env in (team, individual):
        env.reset(options=exact_start(env))
    for actions in ACTIONS:
        _, team_rewards, _, _, team_infos = team.step(actions)
        _, ind_rewards, _, _, ind_infos = individual.step(actions)
        assert team_rewards["master"] == team_rewards["slave"]
        assert ind_rewards["master"] != ind_rewards["slave"]
        assert team_rewards["master"] == pytest.approx(0.5 * (ind_rewards["master"] + ind_rewards["slave"]), abs=TOL)
        for key in REWARD_KEYS:
            for name, value in team_infos["slave"][key].items():
                mean = 0.5 * (ind_infos["master"][key][name] + ind_infos["slave"][key][name])
                assert value == pytest.approx(mean, abs=TOL), (key, name)
        for agent in team_infos:
            assert_sum_rule(team_rewards[agent], team_infos[agent])


@pytest.mark.parametrize("mode", ["team", "individual"])
def test_default_weights_reproduce_the_env_reward_exactly(mode):
    plain = cable_comanip_env.parallel_env(reward__mode=mode)
    wrapped = weighted_terms(cable_comanip_env.parallel_env(reward__mode=mode))
    assert wrapped.rule.weights == plain.config.reward
    plain.reset(seed=3)
    wrapped.reset(seed=3)
    policy = AdmittancePolicy(plain)
    observations = None
    rounding = {"master": np.array([-0.36822703, -0.08145498, -0.24105966], np.float32),
                "slave": np.array([0.2994231, 0.01986105, -0.14622837], np.float32)}
    for step in range(40):
        actions = rounding if step == 0 else ACTIONS[step % 2] if step < 6 else policy.act(observations)
        observations, expected, _, _, plain_infos = plain.step(actions)
        _, rewards, _, _, infos = wrapped.step(actions)
        for agent in expected:
            assert rewards[agent] == expected[agent]
            values = infos[agent]["reward_term_values"]
            for name, value in plain_infos[agent]["reward_terms"].items():  # the env's terms, re-weighed
                assert values[name] == value
            assert infos[agent]["reward_components"] == weighted_components(values, wrapped.rule.weights)


@pytest.mark.parametrize("mode", ["team", "individual"])
def test_the_env_and_weighted_terms_share_one_reward_for_any_weights(mode):
    reward = {**ALL_WEIGHTS, "mode": mode, "tension_band_limits": [3.9, 4.0]}
    plain = cable_comanip_env.parallel_env(reward=reward)
    wrapped = weighted_terms(cable_comanip_env.parallel_env(reward=reward))
    _, infos = plain.reset(options=exact_start(plain))
    wrapped.reset(options=exact_start(wrapped))
    assert set(infos["master"]["reward_terms"]) == set(TERM_NAMES)
    assert infos["master"]["reward_terms"]["effort"] == infos["master"]["reward_terms"]["action_rate"] == 0.0
    for actions in ACTIONS * 2:
        _, expected, _, _, plain_infos = plain.step(actions)
        _, rewards, _, _, infos = wrapped.step(actions)
        for agent in expected:
            assert plain_infos[agent]["reward_terms"] == infos[agent]["reward_term_values"]
            assert rewards[agent] == expected[agent]
    assert plain_infos["master"]["reward_terms"]["action_rate"] > 0


def test_the_env_reports_the_always_terms_and_the_weighted_others():
    env = cable_comanip_env.parallel_env()
    _, infos = env.reset(seed=0)
    assert tuple(infos["slave"]["reward_terms"]) == REWARD_TERMS
    env = cable_comanip_env.parallel_env(reward={"tension_band": 0.5})
    env.reset(seed=0)
    _, _, _, _, infos = env.step(ACTIONS[0])
    assert tuple(infos["slave"]["reward_terms"]) == REWARD_TERMS + ("tension_band",)


def test_the_env_refuses_a_band_that_does_not_fit_a_cable():
    with pytest.raises(ConfigError, match=r"tension_band_limits low=3\.0 N is not below .* slave cable"):
        cable_comanip_env.parallel_env(cables__slave__breaking_tension=6.0, reward={"tension_band_limits": [3.0, None]})


def test_default_weights_reproduce_the_centralized_view_reward_exactly():
    plain, wrapped = CentralizedView(), weighted_terms(CentralizedView())
    plain.reset(seed=6)
    wrapped.reset(seed=6)
    for actions in ACTIONS * 3:
        action = np.concatenate([actions["master"], actions["slave"]])
        assert wrapped.step(action)[1] == plain.step(action)[1]


def test_re_weighting_a_scenario_keeps_its_other_weights():
    env = cable_comanip_env.parallel_env(reward={"effort": 0.05, "storage": 0.2, "tension_band_limits": [1.0, 9.0]})
    weights = weighted_terms(env, position=3.0).rule.weights
    assert (weights.position, weights.effort, weights.storage, weights.tension_band_limits) == (3.0, 0.05, 0.2,
                                                                                                (1.0, 9.0))


def test_action_rate_restarts_at_reset():
    env = weighted_terms(cable_comanip_env.parallel_env(), mode="individual", action_rate=1.0)
    env.reset(seed=0)
    env.step(ACTIONS[0])
    env.reset(seed=0)
    _, _, _, _, infos = env.step(ACTIONS[1])
    assert infos["master"]["reward_term_values"]["action_rate"] == 0.0


def test_tension_band_default_limits_by_hand():
    # Slave breaking tension 6 N: its default band is [0.5, 3] N, below its ~3.8 N start tension.
    env = weighted_terms(cable_comanip_env.parallel_env(cables__slave__breaking_tension=6.0),
                         mode="individual", tension_band=1.0)
    env.reset(options=exact_start(env))
    _, _, terminations, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
    assert not terminations["slave"]
    slave, master = infos["slave"], infos["master"]
    assert slave["cable_tension"] > 3.0
    assert slave["reward_term_values"]["tension_band"] == pytest.approx((slave["cable_tension"] - 3.0) ** 2, abs=TOL)
    assert 0.5 < master["cable_tension"] < 20.0 and master["reward_term_values"]["tension_band"] == 0.0
    assert slave["reward_components"]["tension_band"] == -slave["reward_term_values"]["tension_band"]


def test_tension_band_below_low_on_the_centralized_view():
    low, high = 10.0, 12.0  # both cables are slack with respect to this band
    env = weighted_terms(CentralizedView(), tension_band=2.0, tension_band_limits=[low, high])
    env.reset(options=exact_start(env))
    _, reward, _, _, info = env.step(np.zeros(6, np.float32))
    t_master, t_slave = info["cable_tensions"]
    expected = 0.5 * ((low - t_master) ** 2 + (low - t_slave) ** 2)
    assert expected > 0
    assert info["reward_term_values"]["tension_band"] == pytest.approx(expected, abs=TOL)
    assert info["reward_components"]["tension_band"] == pytest.approx(-2.0 * expected, abs=TOL)
    assert_sum_rule(reward, info)


# ----------------------------------------------------------------------------- Gymnasium views
@pytest.mark.parametrize("controlled", list(VIEWS))
def test_gym_view_terms_by_hand(controlled):
    env = weighted_terms(view(controlled), **ALL_WEIGHTS)
    assert isinstance(env, RewardGymWrapper) and isinstance(env, gymnasium.Wrapper)
    assert env.unwrapped.controlled_agents == controlled
    _, info = env.reset(options=exact_start(env))
    assert info["reward_components"] == {}
    k = len(controlled)
    config = env.unwrapped.config
    breaking = [config.cables[config.agents.index(a)].breaking_tension for a in controlled]
    previous = None
    for actions in ACTIONS:
        action = np.concatenate([actions[a] for a in controlled])
        _, reward, _, _, info = env.step(action)
        a = np.clip(action.astype(float), -1, 1).reshape(k, 3)
        expected = {"position_error": info["load_position_error"], "attitude_error": info["load_attitude_error"],
                    "effort": np.mean([sq(r) for r in a]),
                    "action_rate": 0.0 if previous is None else np.mean([sq(r) for r in a - previous]),
                    "tension_band": np.mean([band(t, 0.5, 0.5 * b) for t, b in zip(info["cable_tensions"], breaking)]),
                    "storage": info["storage"]}
        for term, value in expected.items():
            assert info["reward_term_values"][term] == pytest.approx(value, abs=TOL), term
        assert reward == pytest.approx(weighted_sum(expected), abs=TOL)
        assert_sum_rule(reward, info)
        previous = a
    assert info["reward_term_values"]["action_rate"] > 0


def test_gym_view_ignores_mode():
    rewards = []
    for mode in ("team", "individual"):
        env = weighted_terms(CentralizedView(), mode=mode)
        env.reset(seed=1)
        rewards.append([env.step(np.concatenate([a["master"], a["slave"]]))[1] for a in ACTIONS])
    assert rewards[0] == rewards[1]


# ----------------------------------------------------------------------------- sum rule, stacking
def test_sum_rule_for_stacked_wrappers_on_the_parallel_env():
    env = stack(cable_comanip_env.parallel_env())
    assert isinstance(env, RewardParallelWrapper)
    observations, _ = env.reset(seed=2)
    policy = AdmittancePolicy(env)
    for step in range(30):
        actions = ACTIONS[step % 2] if step < 4 else policy.act(observations)
        observations, rewards, _, _, infos = env.step(actions)
        for agent in rewards:
            components = infos[agent]["reward_components"]
            assert tuple(components) == WEIGHT_NAMES + ("shaping", "success_bonus", "termination_penalty")
            assert_sum_rule(rewards[agent], infos[agent])


def test_sum_rule_for_stacked_wrappers_on_a_gym_view():
    env = stack(SlaveOnlyView())
    env.reset(seed=2)
    for step in range(30):
        _, reward, terminated, truncated, info = env.step(ACTIONS[step % 2]["slave"] if step < 4 else np.zeros(3))
        assert_sum_rule(reward, info)
        assert isinstance(reward, float)


@pytest.mark.parametrize("env_id", sorted(cable_comanip_env.GYM_IDS))
def test_sum_rule_on_the_registered_views(env_id):
    """The real views: wrappers on top of gym.make, and a view over a wrapped parallel env."""
    on_top = stack(gymnasium.make(env_id))
    assert isinstance(on_top, RewardGymWrapper)
    registered = gymnasium.make(env_id).unwrapped
    underneath = type(registered)(parallel_env=stack(cable_comanip_env.parallel_env()))
    for env in (on_top, underneath):
        env.reset(seed=3)
        for _ in range(20):
            _, reward, _, _, info = env.step(np.full(env.action_space.shape, 0.01, np.float32))
            assert_sum_rule(reward, info)
            assert "load_position_error" in info and "other" not in info["reward_components"]
            assert len(info["cable_tensions"]) == len(env.unwrapped.controlled_agents)


def test_additive_wrapper_keeps_the_env_reward_as_a_component():
    plain = cable_comanip_env.parallel_env()
    env = success_bonus(cable_comanip_env.parallel_env(), bonus=0.25)
    plain.reset(seed=4)
    env.reset(seed=4)
    _, expected, _, _, _ = plain.step(ACTIONS[0])
    _, rewards, _, _, infos = env.step(ACTIONS[0])
    assert infos["slave"]["reward_components"] == {"env": expected["slave"], "success_bonus": 0.0}
    assert rewards["slave"] == expected["slave"]


def test_metrics_are_untouched():
    plain = cable_comanip_env.parallel_env()
    env = stack(cable_comanip_env.parallel_env())
    for e in (plain, env):
        e.reset(seed=5)
    for actions in ACTIONS * 3:
        obs_a, _, term_a, trunc_a, infos_a = plain.step(actions)
        obs_b, _, term_b, trunc_b, infos_b = env.step(actions)
        assert term_a == term_b and trunc_a == trunc_b
        for agent in infos_a:
            np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
            assert "reward_components" not in infos_a[agent]
            assert {k: v for k, v in infos_b[agent].items() if k not in REWARD_KEYS} == infos_a[agent]


def test_inner_infos_are_not_modified():
    inner = cable_comanip_env.parallel_env()
    returned = []
    step = inner.step

    def recording_step(actions):
        result = step(actions)
        returned.append({agent: dict(info) for agent, info in result[4].items()})  # as the env returned them
        returned.append(result[4])  # the dicts themselves, after the wrappers saw them
        return result

    inner.step = recording_step
    env = stack(inner)
    env.reset(seed=0)
    env.step(ACTIONS[0])
    assert returned[1] == returned[0]
    assert all(key not in info for info in returned[1].values() for key in REWARD_KEYS)


# ----------------------------------------------------------------------------- potential shaping
def episode(env, actions_of, agent=None):
    """One episode from the exact start: (infos from the reset on, rewards, (terminated, truncated)).

    For a parallel env, those of `agent`; `agent=None` for a Gymnasium env.
    """
    pick = (lambda x: x) if agent is None else (lambda x: x[agent])
    _, info = env.reset(options=exact_start(env))
    infos, rewards = [pick(info)], []
    while True:
        _, reward, terminated, truncated, info = env.step(actions_of(len(rewards)))
        infos.append(pick(info))
        rewards.append(pick(reward))
        assert_sum_rule(pick(reward), pick(info))
        if pick(terminated) or pick(truncated):
            return infos, rewards, (pick(terminated), pick(truncated))


def check_shaping(infos, flags, gamma, scale):
    """F_t = gamma Phi(s_t+1) - Phi(s_t) and the telescoping shaped return."""
    shaping = [info["reward_components"]["shaping"] for info in infos[1:]]
    phi = [-scale * info["storage"] for info in infos]
    if flags[0]:  # terminated: the absorbing state has Phi = 0
        phi[-1] = 0.0
    for t, value in enumerate(shaping):
        assert value == pytest.approx(gamma * phi[t + 1] - phi[t], abs=TOL)
    shaped_return = sum(gamma ** t * f for t, f in enumerate(shaping))
    assert shaped_return == pytest.approx(gamma ** len(shaping) * phi[-1] - phi[0], rel=1e-9, abs=1e-12)
    return shaping


def test_shaping_on_truncation_uses_the_real_potential():
    gamma, scale = 0.9, 2.0
    env = potential_shaping(cable_comanip_env.parallel_env(time_limit=0.2), gamma, scale)
    for agent in env.possible_agents:
        infos, _, flags = episode(env, lambda t: ACTIONS[t % 2], agent)
        assert flags == (False, True) and len(infos) == 11 and infos[-1]["storage"] > 0
        shaping = check_shaping(infos, flags, gamma, scale)
        assert shaping[-1] == pytest.approx(gamma * -scale * infos[-1]["storage"] + scale * infos[-2]["storage"],
                                            abs=TOL)


def test_shaping_on_termination_uses_zero_potential():
    gamma, scale = 0.97, 1.0
    env = potential_shaping(cable_comanip_env.parallel_env(), gamma, scale)
    infos, _, flags = episode(env, lambda t: {"master": np.ones(3, np.float32), "slave": np.zeros(3)}, "slave")
    assert flags == (True, False) and infos[-1]["termination_reason"] is not None
    shaping = check_shaping(infos, flags, gamma, scale)
    assert shaping[-1] == pytest.approx(scale * infos[-2]["storage"], abs=TOL)  # gamma * 0 - Phi(s_T-1)


def test_shaping_on_a_gym_view():
    gamma, scale = 0.99, 0.5
    env = potential_shaping(CentralizedView(time_limit=0.3), gamma, scale)
    infos, _, flags = episode(env, lambda t: np.concatenate([ACTIONS[t % 2]["master"], ACTIONS[t % 2]["slave"]]))
    assert flags == (False, True)
    check_shaping(infos, flags, gamma, scale)


# ----------------------------------------------------------------------------- bonus and penalty
def test_success_bonus_every_step_or_once():
    for once, expected in ((False, [0.5, 0.5, 0.5]), (True, [0.5, 0.0, 0.0])):
        env = success_bonus(cable_comanip_env.parallel_env(), bonus=0.5, once=once)
        env.reset(options=exact_start(env, offset=(0, 0, 0), rpy_offset=(0, 0, 0)))
        got = []
        for _ in expected:
            _, rewards, _, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
            assert infos["master"]["is_success"]
            got.append(infos["master"]["reward_components"]["success_bonus"])
            assert_sum_rule(rewards["master"], infos["master"])
        assert got == expected
    env = success_bonus(cable_comanip_env.parallel_env(), bonus=0.5)
    env.reset(options=exact_start(env))
    _, _, _, _, infos = env.step(ACTIONS[0])
    assert not infos["slave"]["is_success"] and infos["slave"]["reward_components"]["success_bonus"] == 0.0


def test_termination_penalty_only_on_the_failing_step():
    env = termination_penalty(cable_comanip_env.parallel_env(), penalty=7.0)
    env.reset(options=exact_start(env))
    penalties = []
    while env.agents:
        _, rewards, terminations, _, infos = env.step({"master": np.ones(3, np.float32), "slave": np.zeros(3)})
        penalties.append(infos["slave"]["reward_components"]["termination_penalty"])
        assert_sum_rule(rewards["slave"], infos["slave"])
    assert terminations["slave"] and infos["slave"]["termination_reason"] is not None
    assert penalties[-1] == -7.0 and set(penalties[:-1]) == {0.0} and len(penalties) > 1


def test_alive_bonus_on_every_step_but_the_failing_one():
    env = alive_bonus(cable_comanip_env.parallel_env(), bonus=2.5)
    env.reset(options=exact_start(env))
    bonuses = []
    while env.agents:
        _, rewards, terminations, _, infos = env.step({"master": np.ones(3, np.float32), "slave": np.zeros(3)})
        bonuses.append(infos["master"]["reward_components"]["alive_bonus"])
        assert_sum_rule(rewards["master"], infos["master"])
        assert rewards["master"] == pytest.approx(infos["master"]["reward_components"]["env"] + bonuses[-1], abs=TOL)
    assert terminations["master"] and bonuses[-1] == 0.0 and set(bonuses[:-1]) == {2.5}
    truncated = alive_bonus(SlaveOnlyView(time_limit=0.1), bonus=2.5)
    truncated.reset(seed=0)
    for _ in range(5):
        _, _, _, done, info = truncated.step(np.zeros(3, np.float32))
        assert info["reward_components"]["alive_bonus"] == 2.5  # truncation is no failure
    assert done
    with pytest.raises(ConfigError, match="alive_bonus.bonus"):
        AliveBonusRule(-1.0)


def test_no_termination_penalty_on_truncation():
    env = termination_penalty(SlaveOnlyView(time_limit=0.1), penalty=7.0)
    env.reset(seed=0)
    for _ in range(5):
        _, reward, terminated, truncated, info = env.step(np.zeros(3, np.float32))
        assert info["reward_components"]["termination_penalty"] == 0.0
    assert truncated and not terminated


@pytest.mark.parametrize("terminated, truncated, reason, expected", [
    (True, False, "cable_broken", -7.0), (False, True, None, 0.0), (False, True, "cable_broken", 0.0),
    (True, False, None, 0.0), (False, False, None, 0.0)])
def test_termination_penalty_rule(terminated, truncated, reason, expected):
    rule = TerminationPenaltyRule(7.0)
    data = one_copy_step([{"load_position_error": 0.1, "load_attitude_error": 0.2, "storage": 0.3, "is_success": False,
                           "termination_reason": reason}], [terminated], rule.reads)
    contribution = rule.step(rule.memory(1, [(0,)]), data, np.ones(1, bool))
    assert contribution.of(0, copy=0) == ({"termination_penalty": expected}, None)


# ----------------------------------------------------------------------------- weights and bad input
def test_weights_defaults_mapping_and_keywords():
    env = cable_comanip_env.parallel_env(reward={"effort": 0.05, "mode": "individual"})
    weights = weighted_terms(env).rule.weights
    assert (weights.position, weights.attitude, weights.effort, weights.mode.value) == (1.0, 1.0, 0.05, "individual")
    assert (weights.action_rate, weights.tension_band, weights.storage) == (0.0, 0.0, 0.0)
    weights = weighted_terms(env, {"effort": 0.2, "storage": 0.1, "mode": "team"}, effort=0.3).rule.weights
    assert (weights.effort, weights.storage, weights.mode.value) == (0.3, 0.1, "team")
    given = RewardWeights(position=2.0)
    assert weighted_terms(env, given, attitude=0.5).rule.weights == RewardWeights(position=2.0, attitude=0.5)


@pytest.mark.parametrize("kwargs, message", [
    ({"positon": 1.0}, r"unknown reward key 'positon'; did you mean 'position'\?"),
    ({"weights": {"action_rat": 1.0}}, r"did you mean 'action_rate'\?"),
    ({"zzz": 1.0}, r"unknown reward key 'zzz'; expected one of"),
    ({"effort": -0.1}, r"reward\.effort=-0\.1 must be >= 0"),
    ({"storage": float("nan")}, r"reward\.storage=nan is not finite"),
    ({"attitude": "a lot"}, r"reward\.attitude='a lot' is not a number"),
    ({"mode": "everyone"}, r"reward\.mode='everyone' must be one of"),
    ({"tension_band": (0.5, 2.0)}, r"give the band as tension_band_limits"),
    ({"tension_band_limits": (2.0, 1.0)}, r"needs high > low"),
    ({"tension_band_limits": (-1.0, 2.0)}, r"low=-1\.0 must be >= 0"),
    ({"tension_band_limits": 3.0}, r"must be \(low, high\)"),
    ({"tension_band_limits": (30.0, None)}, r"not below the default high 20\.0 N .* master cable"),
    ({"weights": [1.0]}, r"weights must be a mapping"),
    ({"weights": {"q" * 5000: 1.0}}, r"unknown reward key 'qqqq"),
])
def test_bad_weights(kwargs, message):
    with pytest.raises(ConfigError, match=message) as error:
        weighted_terms(cable_comanip_env.parallel_env(), **kwargs)
    assert len(str(error.value)) < 300  # values quoted short


@pytest.mark.parametrize("wrapper, kwargs, message", [
    (potential_shaping, {"gamma": 0.0}, r"gamma=0\.0 must be in \(0, 1\]"),
    (potential_shaping, {"gamma": 1.01}, r"gamma=1\.01 must be in \(0, 1\]"),
    (potential_shaping, {"gamma": float("nan")}, r"gamma=nan is not finite"),
    (potential_shaping, {"gamma": 0.9, "scale": -1.0}, r"scale=-1\.0 must be >= 0"),
    (success_bonus, {"bonus": -1.0}, r"bonus=-1\.0 must be >= 0"),
    (success_bonus, {"once": "yes"}, r"once='yes' must be True or False"),
    (termination_penalty, {"penalty": float("inf")}, r"penalty=inf is not finite"),
])
def test_bad_wrapper_arguments(wrapper, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        wrapper(cable_comanip_env.parallel_env(), **kwargs)


class NotOurGymEnv(gymnasium.Env):
    observation_space = spaces.Box(-1, 1, (1,))
    action_space = spaces.Box(-1, 1, (1,))


@pytest.mark.parametrize("wrapper", [weighted_terms, lambda env: potential_shaping(env, 0.9), success_bonus,
                                     termination_penalty])
def test_wrapping_something_else_is_refused(wrapper):
    with pytest.raises(TypeError, match="wrap a pettingzoo.ParallelEnv or a gymnasium.Env, got object"):
        wrapper(object())
    with pytest.raises(TypeError, match="an AEC env: use cable_comanip_env.parallel_env"):
        wrapper(cable_comanip_env.env())
    with pytest.raises(ValueError, match="NotOurGymEnv has no EnvConfig 'config'"):
        wrapper(NotOurGymEnv())
    learner_less = SlaveOnlyView()
    learner_less.controlled_agents = ()
    with pytest.raises(ValueError, match="has no 'controlled_agents'"):
        wrapper(learner_less)


# ----------------------------------------------------------------------------- PettingZoo API
@pytest.mark.filterwarnings("ignore:reset ignores unknown option", "ignore:We recommend agents to be named",
                            "ignore:Agents have different observation space sizes",
                            "ignore:Observations are different shapes")
def test_parallel_api_on_stacked_wrappers():
    parallel_api_test(stack(cable_comanip_env.parallel_env(time_limit=1.0)), num_cycles=100)


def test_wrapped_parallel_env_forwards_the_env_api():
    inner = cable_comanip_env.parallel_env()
    env = stack(inner)
    assert env.unwrapped is inner and env.config is inner.config
    assert env.possible_agents == ["master", "slave"] and env.agents == []
    env.reset(seed=0)
    assert env.agents == ["master", "slave"]
    assert env.observation_space("slave") is inner.observation_space("slave")
    assert env.action_space("master") is inner.action_space("master")
    assert env.observation_layout("master") == inner.observation_layout("master")
    np.testing.assert_array_equal(env.state(), inner.state())
    assert math.isfinite(float(env.state()[0]))


def test_the_reward_module_is_the_only_reward_code():
    """The wrappers hold no rule of their own: they are the array rules of envs/reward_rules.py, which
    import the task's kernel and weights instead of declaring their own."""
    import cable_comanip_env.envs.reward_rules as rules
    import cable_comanip_env.envs.reward_wrappers as wrappers
    from cable_comanip_env.task import kernels

    assert rules.learner_terms_kernel is kernels.learner_terms
    assert rules.weighted_components is rewards.weighted_components
    assert rules.RewardWeights is RewardWeights
    for name in ("AliveBonusRule", "PotentialShapingRule", "SuccessBonusRule", "TerminationPenaltyRule",
                 "WeightedTermsRule", "RewardRule", "resolve_weights"):
        assert getattr(wrappers, name) is getattr(rules, name), name
    for module in (rules, wrappers):
        for name in ("RewardTermWeights", "effort", "action_rate", "tension_band", "learner_terms", "Learner",
                     "StepData"):
            assert not hasattr(module, name), (module.__name__, name)


@pytest.mark.parametrize("view", [False, True])
def test_one_wrapper_of_several_rules_equals_the_chain_of_one_rule_wrappers(view):
    """The training envs' stack in one wrapper (one conversion a step) against the five wrapper
    functions chained in the same order: every reward and info equal, bit for bit, through
    terminations and resets; and the same printed name."""
    from cable_comanip_env.envs import reward_wrappers
    from cable_comanip_env.envs.batched_rewards import parse_spec
    from cable_comanip_env.envs.reward_wrappers import wrap
    from cable_comanip_env.envs.views import SingleAgentView

    spec = {"weighted_terms": {"position": 5.0, "attitude": 1.0, "effort": 0.01, "action_rate": 0.1,
                               "tension_band": 0.5}, "potential_shaping": {"scale": 1.0},
            "alive_bonus": {"bonus": 10.0}, "success_bonus": {"bonus": 5.0, "once": True},
            "termination_penalty": {"penalty": 100.0}}
    gamma = 0.99

    def base():
        env = cable_comanip_env.parallel_env()
        return SingleAgentView("slave", parallel_env=env) if view else env

    def chain():
        env = base()
        for name, arguments in spec.items():
            arguments = dict(arguments, gamma=gamma) if name == "potential_shaping" else arguments
            env = getattr(reward_wrappers, name)(env, **arguments)
        return env

    stacked = base()
    stacked = wrap(stacked, [rule for _, rule in parse_spec(stacked.unwrapped.config, spec, gamma)])
    chained = chain()
    if not view:
        assert str(stacked) == str(chained)
    rng = np.random.default_rng(2)
    pulls = {"master": np.float32([1.0, 0.0, 1.0]), "slave": np.float32([-1.0, 0.0, 1.0])}  # stretch to a break
    terminated = False
    for episode in range(3):
        first = [env.reset(seed=episode) for env in (stacked, chained)]
        assert first[0][1] == first[1][1]
        for _ in range(400):
            if view:
                action = pulls["slave"] if episode == 2 else rng.uniform(-0.2, 0.2, 3).astype(np.float32)
                got, want = stacked.step(action), chained.step(action)
                done, terminated = got[2] or got[3], terminated or got[2]
            else:
                actions = dict(pulls) if episode == 2 else {
                    a: rng.uniform(-0.2, 0.2, 3).astype(np.float32) for a in stacked.possible_agents}
                got, want = stacked.step(actions), chained.step(actions)
                done, terminated = not stacked.agents, terminated or any(got[2].values())
            for g, w in zip(got[1:], want[1:]):
                assert g == w
            if done:
                break
    assert terminated, "the pushed episode should end in a termination (the penalty's step)"


def test_precision_bonus_is_bounded_and_peaks_at_the_target():
    """bonus exp(-e_p / s_p - e_R / s_R) of the step's errors, the scales the success tolerances by
    default: ``bonus`` at the target, ``bonus / e`` one position tolerance off, less farther away."""
    from cable_comanip_env.envs.reward_wrappers import PrecisionBonusRule, precision_bonus

    env = precision_bonus(cable_comanip_env.parallel_env(), bonus=3.0)
    task = env.unwrapped.config.task
    env.reset(options=exact_start(env))
    for _ in range(20):
        _, rewards, _, _, infos = env.step({a: np.zeros(3, np.float32) for a in env.possible_agents})
        info = infos["master"]
        expected = 3.0 * math.exp(-info["load_position_error"] / task.success_position_tolerance
                                  - info["load_attitude_error"] / task.success_attitude_tolerance)
        assert info["reward_components"]["precision_bonus"] == pytest.approx(expected, rel=1e-12)
        assert 0.0 < info["reward_components"]["precision_bonus"] <= 3.0
        assert_sum_rule(rewards["master"], info)
    rule = PrecisionBonusRule(2.0, 0.02, 0.1)
    from cable_comanip_env.envs.reward_rules import StepArrays

    data = StepArrays(position_error=np.array([[0.0, 0.02, 0.2]]), attitude_error=np.zeros((1, 3)))
    paid = rule.step({}, data, np.ones(1, bool)).components["precision_bonus"]
    np.testing.assert_allclose(paid, [[2.0, 2.0 / math.e, 2.0 * math.exp(-10.0)]], rtol=1e-12)
    for bad in ({"bonus": -1.0}, {"position_scale": 0.0}, {"attitude_scale": float("nan")}):
        with pytest.raises(ConfigError, match="precision_bonus"):
            PrecisionBonusRule(**{"bonus": 1.0, "position_scale": 0.02, "attitude_scale": 0.1, **bad})

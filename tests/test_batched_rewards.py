"""The reward wrappers on the batched env (envs/batched_rewards.py) against the single-env wrapper stack.

Every copy's shaped reward, components and term values are checked, step by step, against
``learning.learner_envs.make_parallel_env(scenario, overrides, reward, gamma)`` (the parallel env
under the reward wrappers), copy ``i`` reset with seed ``s + i`` and then without a seed after
each of its episodes, with actions that end episodes both by failures and by the time limit: both
paths run the same rule objects (envs/reward_rules.py), so they agree to 1e-12 (the batched env's
infos may differ from the single env's in the last bits) and bit for bit on the loop backend.
Held copies (``step(hold=)``, the views' NEXT_STEP autoreset) pay 0 and keep their memory.
"""

import numpy as np
import pytest

import cable_comanip_env
from cable_comanip_env import ConfigError
from cable_comanip_env.envs import reward_wrappers
from cable_comanip_env.envs.batched import batched_env
from cable_comanip_env.envs.batched_rewards import (
    COMPONENT_PREFIX, REWARD_KEYS, TERM_VALUE_PREFIX, BatchedRewardEnv, wrap_rewards)
from cable_comanip_env.learning import hyperparams
from cable_comanip_env.learning.learner_envs import make_parallel_env

SCENARIO = "paper_regulation"
N = 4
SEED = 11
GAMMA = 0.99
STEPS = 160
TOL = 1e-12
# 50 steps per episode; success tolerances near the start's errors, so is_success comes and goes.
OVERRIDES = {"time_limit": 1.0, "success_position_tolerance": 0.35, "success_attitude_tolerance": 0.45}
# Saturated pushes (master +x, slave -x, both up): an overspeed failure within an episode.
PUSH = {"master": np.array([8.0, 0.0, 8.0]), "slave": np.array([-8.0, 0.0, 8.0])}
TERMS_ALL = {"position": 2.0, "attitude": 0.5, "effort": 0.1, "action_rate": 0.5, "tension_band": 0.3,
             "storage": 0.2, "tension_band_limits": [4.0, 5.0]}


def ppo_spec():
    """The ``reward:`` spec of configs/hyperparams/ppo.yaml (every rule)."""
    return hyperparams.load_hyperparams("ppo", "slave-only").reward


SPECS = {
    "ppo_default": ppo_spec(),
    "weighted_terms_env_weights": {"weighted_terms": {}},
    "weighted_terms_team": {"weighted_terms": dict(TERMS_ALL)},
    "weighted_terms_individual": {"weighted_terms": {**TERMS_ALL, "mode": "individual"}},
    "potential_shaping": {"potential_shaping": {"scale": 0.5}},
    "alive_bonus": {"alive_bonus": {"bonus": 2.0}},
    "precision_bonus": {"precision_bonus": {"bonus": 4.0, "position_scale": 0.05}},
    "success_bonus": {"success_bonus": {"bonus": 3.0}},
    "success_bonus_once": {"success_bonus": {"bonus": 3.0, "once": True}},
    "termination_penalty": {"termination_penalty": {"penalty": 50.0}},
    "everything_individual": {"weighted_terms": {**TERMS_ALL, "mode": "individual"},
                              "potential_shaping": {"scale": 2.0}, "alive_bonus": {"bonus": 1.0},
                              "success_bonus": {"bonus": 1.0, "once": True}, "termination_penalty": {}},
}


def actions_at(rng, step):
    """Random actions (N, 3) per agent, beyond [-1, 1]; copies take turns pushing to a failure
    (staggered so that a failure and a time limit fall on one step)."""
    pushing = (step + 7 * np.arange(N)) % 60 < 30
    return {a: np.where(pushing[:, None], PUSH[a], 0.0) + rng.normal(0.0, 1.5, (N, 3)) for a in PUSH}


def close(value, reference, tol=TOL):
    return abs(float(value) - float(reference)) <= tol * max(1.0, abs(float(reference)))


class Twins:
    """A wrapped batched env of N copies and the N wrapped single envs it must equal, stepped with
    the same actions; :meth:`step` checks every row (counting what happened, for coverage asserts)."""

    def __init__(self, spec, scenario=SCENARIO, overrides=OVERRIDES, gamma=GAMMA, copies=N, tol=TOL):
        self.n, self.tol = copies, tol
        self.env = wrap_rewards(batched_env(copies, scenario, **overrides), spec, gamma)
        self.singles = [make_parallel_env(scenario, overrides, spec, gamma) for _ in range(copies)]
        self.agents = self.env.possible_agents
        self.counts = dict(terminated=0, truncated=0, failures_and_ends_together=0, success=0, success_unpaid=0,
                           band=0, rate=0, diverged=0, held=0)

    def reset(self, seed=SEED):
        env = self.env
        _, infos = env.reset(seed=seed)
        for i, single in enumerate(self.singles):
            _, single_infos = single.reset(seed=seed + i)
            assert all(single_infos[a].get("reward_components", {}) == {} for a in self.agents)
        keys = [COMPONENT_PREFIX + name for name in env.component_names] + \
            [TERM_VALUE_PREFIX + name for name in env.term_names]
        for a in self.agents:  # fixed keys: zeros at reset
            assert keys == [k for k in infos[a] if k.startswith(("reward_component", "reward_term_value"))]
            for key in keys:
                np.testing.assert_array_equal(infos[a][key], np.zeros(self.n))

    def step(self, actions, label="", hold=None):
        """One step of both; `hold` (N,) bool: the batched env holds those copies, whose single envs
        are not stepped (their rows must pay 0 and their memory must carry over)."""
        env, agents, counts = self.env, self.agents, self.counts
        _, rewards, terminations, truncations, infos = env.step(actions, hold=hold)
        ended = terminations[agents[0]] | truncations[agents[0]]
        counts["terminated"] += int(terminations[agents[0]].sum())
        counts["truncated"] += int(truncations[agents[0]].sum())
        counts["failures_and_ends_together"] += int(terminations[agents[0]].any() and truncations[agents[0]].any())
        for i, single in enumerate(self.singles):
            if hold is not None and hold[i]:
                counts["held"] += 1
                for a in agents:
                    assert rewards[a][i] == 0.0 and not terminations[a][i] and not truncations[a][i]
                    for key in env.component_names:
                        assert infos[a][COMPONENT_PREFIX + key][i] == 0.0, (label, i, a, key)
                    for key in env.term_names:
                        assert infos[a][TERM_VALUE_PREFIX + key][i] == 0.0, (label, i, a, key)
                continue
            _, r, te, tr, info = single.step({a: actions[a][i] for a in agents})
            for a in agents:
                where = f"{label}, copy {i}, {a}"
                assert te[a] == terminations[a][i] and tr[a] == truncations[a][i], where
                assert close(rewards[a][i], r[a], self.tol), (where, rewards[a][i], r[a])
                components = info[a].get("reward_components")
                if components is None:  # no rule: the env's own reward, no keys
                    assert not [k for k in infos[a] if k.startswith(COMPONENT_PREFIX)], where
                    continue
                assert tuple(components) == env.component_names, where
                for name, value in components.items():
                    assert close(infos[a][COMPONENT_PREFIX + name][i], value, self.tol), (where, name)
                    if ended[i]:  # the final infos hold the components of the episode's last step
                        assert infos[a]["final_info"][COMPONENT_PREFIX + name][i] == \
                            infos[a][COMPONENT_PREFIX + name][i], (where, name)
                term_values = info[a].get("reward_term_values", {})
                assert set(term_values) == set(env.term_names), where
                for name, value in term_values.items():
                    assert close(infos[a][TERM_VALUE_PREFIX + name][i], value, self.tol), (where, name)
                counts["success"] += components.get("success_bonus", 0.0) > 0.0
                counts["success_unpaid"] += bool(info[a]["is_success"]) and components.get("success_bonus", 1.0) == 0.0
                counts["band"] += term_values.get("tension_band", 0.0) > 0.0
                counts["rate"] += term_values.get("action_rate", 0.0) > 0.0
                counts["diverged"] += info[a]["termination_reason"] == "non_finite_state"
            if te[agents[0]] or tr[agents[0]]:
                single.reset()
        for a in agents:  # the returned reward is the sum of the components, in their order
            assert rewards[a].shape == (self.n,) and rewards[a].dtype == np.float64
            if env.component_names:
                total = sum(infos[a][COMPONENT_PREFIX + name] for name in env.component_names)
                np.testing.assert_array_equal(rewards[a], total)
        return rewards, infos

    def close(self):
        self.env.close()
        for single in self.singles:
            single.close()


def run_both(spec, scenario=SCENARIO, overrides=OVERRIDES, steps=STEPS, gamma=GAMMA, tol=TOL):
    """Run :class:`Twins` of `spec` for `steps` steps of :func:`actions_at`; return its counts."""
    twins = Twins(spec, scenario, overrides, gamma, tol=tol)
    try:
        twins.reset()
        rng = np.random.default_rng(0)
        for step in range(steps):
            twins.step(actions_at(rng, step), f"step {step}")
    finally:
        twins.close()
    return twins.counts


@pytest.mark.parametrize("name", list(SPECS))
def test_every_copy_matches_the_single_env_wrapper_stack(name):
    counts = run_both(SPECS[name])
    # The run covers what the rules' per-copy state depends on: failures, time limits, both in one step.
    assert counts["terminated"] > 0 and counts["truncated"] > 0, counts
    assert counts["failures_and_ends_together"] > 0, counts
    if "success_bonus" in SPECS[name]:
        assert counts["success"] > 0, counts
        if SPECS[name]["success_bonus"].get("once"):
            assert counts["success_unpaid"] > 0, counts  # successes after the first go unpaid
    if "tension_band" in SPECS[name].get("weighted_terms", {}):
        assert counts["band"] > 0 and counts["rate"] > 0, counts


@pytest.mark.parametrize("name", ["everything_individual", "weighted_terms_team", "ppo_default"])
def test_held_copies_keep_their_memory(name):
    """``step(hold=)`` as the vector views' NEXT_STEP autoreset uses it: a copy that ended is held on
    the next step (plus random copies at random steps). A held copy pays 0 and its single env is not
    stepped; every later step still equals the single env's, so no rule stepped on it (the previous
    action, the potential, the paid bonus) and its memory was reset when its episode ended."""
    twins = Twins(SPECS[name])
    try:
        twins.reset()
        rng = np.random.default_rng(4)
        just_ended = np.zeros(N, bool)
        for step in range(STEPS):
            hold = just_ended | (rng.random(N) < 0.15)
            _, infos = twins.step(actions_at(rng, step), f"step {step}", hold=hold if hold.any() else None)
            just_ended = np.asarray(infos["master"].get("_final_info", np.zeros(N, bool)), bool)
    finally:
        twins.close()
    counts = twins.counts
    assert counts["held"] > 20 and counts["terminated"] > 0 and counts["truncated"] > 0, counts


def test_a_bad_hold_is_refused_and_changes_nothing():
    spec = SPECS["everything_individual"]
    env, twin = (wrap_rewards(batched_env(2, SCENARIO, **OVERRIDES), spec, GAMMA) for _ in range(2))
    zero = {a: np.zeros((2, 3)) for a in env.possible_agents}
    for e in (env, twin):
        e.reset(seed=3)
        e.step(zero)
    for bad in (np.array([1, 0]), np.zeros(3, bool), [[True, False]]):
        with pytest.raises(ValueError, match="hold must be a"):
            env.step(zero, hold=bad)
    pushed = {a: np.full((2, 3), 0.5) for a in env.possible_agents}
    got, want = env.step(pushed), twin.step(pushed)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(got[1][agent], want[1][agent])
        for key, value in want[4][agent].items():
            np.testing.assert_array_equal(got[4][agent][key], value, err_msg=key)
    env.close()
    twin.close()


def test_no_rule_is_the_env_itself():
    counts = run_both({}, steps=60)
    assert counts["terminated"] > 0 and counts["truncated"] > 0


def test_the_loop_backend_too():
    """The loop backend's infos are its single envs' own, so the one rule implementation must give the
    single env's rewards, components and term values bit for bit (tolerance 0)."""
    env = batched_env(N, "paper_transport", **OVERRIDES)
    assert env.backend == "loop"
    env.close()
    counts = run_both(SPECS["everything_individual"], scenario="paper_transport", steps=110, tol=0.0)
    assert counts["terminated"] > 0 and counts["truncated"] > 0


def test_a_diverging_copy(monkeypatch, tmp_path):
    """MuJoCo diverges in copy 1 (as in test_batched_env): its reward and components are the single
    env's (the last finite metrics, no potential after the terminal step), and it runs on."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT in the cwd
    twins = Twins(SPECS["everything_individual"], overrides={}, copies=3)
    twins.reset(seed=0)
    rng = np.random.default_rng(2)
    for step in range(3):
        twins.step({a: rng.normal(0.0, 0.5, (3, 3)) for a in twins.agents}, f"step {step}")
    twins.env.unwrapped._physics.qvel[1] = 1.0e300  # a state MuJoCo will refuse, in copy 1 only
    twins.singles[1].unwrapped.data.qvel[:] = 1.0e300
    rewards, infos = twins.step({a: rng.normal(0.0, 0.5, (3, 3)) for a in twins.agents}, "diverged")
    assert twins.counts["diverged"] == 2 and infos["master"]["_final_info"].tolist() == [False, True, False]
    assert infos["master"]["reward_component_termination_penalty"][1] == -100.0
    for step in range(5):
        twins.step({a: rng.normal(0.0, 0.5, (3, 3)) for a in twins.agents}, f"after, step {step}")
    twins.close()


def test_gamma_reaches_the_shaping():
    for gamma in (0.9, 1.0):
        run_both({"potential_shaping": {"scale": 1.0}}, steps=60, gamma=gamma)


def test_the_interface_is_the_batched_envs():
    inner = batched_env(2, SCENARIO, time_limit=0.2)
    env = wrap_rewards(inner, SPECS["ppo_default"], GAMMA)
    assert isinstance(env, BatchedRewardEnv) and env.unwrapped is inner and env.env is inner
    for attribute in ("num_envs", "possible_agents", "model", "frame_skip", "dt", "max_episode_steps", "config",
                      "backend", "metadata", "num_threads", "fallback_reason", "state_space", "observation_format"):
        assert getattr(env, attribute) is getattr(inner, attribute), attribute
    assert env.agents == [] and env.rules == tuple(k for k in REWARD_KEYS if k in SPECS["ppo_default"])  # in order
    for agent in inner.possible_agents:
        assert env.observation_space(agent) == inner.observation_space(agent)
        assert env.action_space(agent) == inner.action_space(agent)
        assert env.observation_layout(agent) == inner.observation_layout(agent)
    observations, infos = env.reset(seed=0)
    assert env.agents == inner.agents == list(inner.possible_agents)
    np.testing.assert_array_equal(env.state(), inner.state())
    assert all(isinstance(v, np.ndarray) and v.shape == (2,) for info in infos.values() for v in info.values()
               if not isinstance(v, dict))
    observations, rewards, terminations, truncations, infos = env.step(
        {a: np.zeros((2, 3)) for a in inner.possible_agents})
    for agent in inner.possible_agents:
        assert observations[agent].shape == (2,) + inner.observation_space(agent).shape
        # numeric arrays only, no nested dicts except Gymnasium's final_info
        assert all(isinstance(v, np.ndarray) for k, v in infos[agent].items() if k != "final_info")
    with pytest.raises(AttributeError):
        env.no_such_attribute
    assert "BatchedRewardEnv" in repr(env)
    env.close()


def test_the_spec_order_is_the_learners():
    assert REWARD_KEYS == hyperparams.REWARD_KEYS


def single_error(name, kwargs, gamma=GAMMA):
    """The error the single-env wrapper raises for these arguments."""
    env = cable_comanip_env.parallel_env()
    if name == "potential_shaping":
        kwargs = {**kwargs, "gamma": gamma}
    with pytest.raises(ValueError) as caught:
        getattr(reward_wrappers, name)(env, **kwargs)
    return caught.value


# Bad values: the batched wrapper refuses them with the single-env wrapper's own error.
BAD_VALUES = [
    ("alive_bonus", {"bonus": -1.0}), ("alive_bonus", {"bonus": float("nan")}),
    ("success_bonus", {"bonus": float("inf")}), ("success_bonus", {"once": "yes"}),
    ("termination_penalty", {"penalty": -5.0}), ("potential_shaping", {"scale": -1.0}),
    ("weighted_terms", {"positon": 1.0}), ("weighted_terms", {"mode": "solo"}),
    ("weighted_terms", {"effort": "a lot"}), ("weighted_terms", {"tension_band_limits": [100.0, None]}),
    ("weighted_terms", {"tension_band_limits": [5.0, 4.0]}), ("weighted_terms", {"weights": 3}),
]


@pytest.mark.parametrize("name,kwargs", BAD_VALUES)
def test_bad_values_are_refused_as_by_the_wrappers(name, kwargs):
    expected = single_error(name, kwargs)
    env = batched_env(2, SCENARIO)
    with pytest.raises(type(expected)) as caught:
        wrap_rewards(env, {name: kwargs}, GAMMA)
    assert str(caught.value) == str(expected)
    env.close()


@pytest.mark.parametrize("gamma", [0.0, 1.5, -0.1, float("nan"), True, None, "fast"])
def test_a_bad_gamma_is_refused_as_by_the_shaping_wrapper(gamma):
    expected = single_error("potential_shaping", {}, gamma)
    env = batched_env(2, SCENARIO)
    with pytest.raises(ValueError) as caught:
        wrap_rewards(env, {"potential_shaping": {}}, gamma)
    assert str(caught.value) == str(expected)
    env.close()


@pytest.mark.parametrize("spec,message", [
    ({"alive_bonsu": {"bonus": 1.0}}, "unknown reward wrapper 'alive_bonsu'; did you mean 'alive_bonus'?"),
    ({"x" * 10_000: {}}, "unknown reward wrapper 'xxxx"),
    ({"alive_bonus": {"bonsu": 1.0}}, "unknown argument 'bonsu' of reward.alive_bonus; did you mean 'bonus'?"),
    ({"success_bonus": {"bonus": 1.0, "twice": True}}, "unknown argument 'twice' of reward.success_bonus"),
    ({"potential_shaping": {"gamma": 0.9}}, "reward.potential_shaping.gamma is the learner's gamma"),
    ({"potential_shaping": {1: 0.9}}, "unknown argument 1 of reward.potential_shaping"),
    ({"alive_bonus": 3.0}, "reward.alive_bonus must be a mapping of arguments"),
    ({"precision_bonus": {"position_scale": 0.0}}, "precision_bonus.position_scale=0.0 must be > 0"),
    ({"alive_bonus": None}, "reward.alive_bonus must be a mapping of arguments"),
    ([("alive_bonus", {})], "reward must be a mapping"),
])
def test_bad_specs_are_refused(spec, message):
    env = batched_env(2, SCENARIO)
    with pytest.raises(ConfigError) as caught:
        wrap_rewards(env, spec, GAMMA)
    assert message in str(caught.value)
    assert len(str(caught.value)) < 400  # values quoted short
    env.close()


def test_a_refused_spec_changes_nothing():
    env, twin = batched_env(2, SCENARIO), batched_env(2, SCENARIO)
    env.reset(seed=5)
    twin.reset(seed=5)
    zero = {a: np.zeros((2, 3)) for a in env.possible_agents}
    env.step(zero)
    twin.step(zero)
    state = env.state().copy()
    for spec in ({"alive_bonus": {"bonus": -1.0}}, {"nope": {}}, {"potential_shaping": {"scale": 1.0}, "x": {}}):
        with pytest.raises(ConfigError):
            wrap_rewards(env, spec, GAMMA)
    with pytest.raises(ConfigError):
        wrap_rewards(env, {"potential_shaping": {}}, 2.0)
    np.testing.assert_array_equal(env.state(), state)
    pushed = {a: np.full((2, 3), 0.5) for a in env.possible_agents}
    result, expected = env.step(pushed), twin.step(pushed)
    for got, want in zip(result[:4], expected[:4]):
        for agent in env.possible_agents:
            np.testing.assert_array_equal(got[agent], want[agent])
    env.close()
    twin.close()


def test_not_a_batched_env_is_refused():
    env = cable_comanip_env.parallel_env()
    with pytest.raises(TypeError, match="BatchedCableEnv"):
        wrap_rewards(env, {}, GAMMA)
    inner = batched_env(2, SCENARIO)
    with pytest.raises(TypeError, match="one reward spec"):
        wrap_rewards(wrap_rewards(inner, {"alive_bonus": {}}, GAMMA), {"success_bonus": {}}, GAMMA)
    inner.close()


def test_bad_actions_change_no_rule_state():
    """A step the inner env refuses leaves every rule's state as it was: the run goes on as the single env's."""
    spec = SPECS["everything_individual"]
    env = wrap_rewards(batched_env(N, SCENARIO, **OVERRIDES), spec, GAMMA)
    twin = wrap_rewards(batched_env(N, SCENARIO, **OVERRIDES), spec, GAMMA)
    env.reset(seed=SEED)
    twin.reset(seed=SEED)
    rng = np.random.default_rng(1)
    for step in range(30):
        actions = actions_at(rng, step)
        if step % 10 == 5:
            bad = {a: v.copy() for a, v in actions.items()}
            bad["slave"][1, 2] = np.nan
            with pytest.raises(ValueError, match="not finite"):
                env.step(bad)
            with pytest.raises(ValueError):
                env.step({"master": actions["master"]})
        got, want = env.step(actions), twin.step(actions)
        for agent in env.possible_agents:
            np.testing.assert_array_equal(got[1][agent], want[1][agent])
    env.close()
    twin.close()

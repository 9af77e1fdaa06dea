"""``CableComanip/SlaveOnly-v0`` for a team of N: one learner for every slave, against the baseline master.

``gym.make_vec`` gives one sub-environment per slave and copy (sub-environment ``L i + k`` is
slave ``k`` of copy ``i``, ``L = N - 1``), each observing its own robot's 15 numbers. Checked here
against a reference written from the parallel env alone: one env per copy reset with seed
``s + L i``, the master on the admittance baseline from its own observation, the slaves on the
sub-environments' actions; observations, rewards, flags and infos agree in both autoreset modes
through truncations and terminations. ``gym.make`` refuses a slave learner for N >= 3 (with the
``make_vec`` route in the error); the master-only and centralized views take any team. The SB3
adapters of a slave-only learner on the batched env and on single env copies give the same slots.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import cable_comanip_env
from baselines import AdmittancePolicy

#: A team of three on a plate and a team of four on a point load.
TEAMS = [dict(num_robots=3, load={"shape": "plate"}), dict(num_robots=4, load={"shape": "point"})]
#: The batched env equals single envs of a larger team to 1e-10 in the state
#: (tests/test_batched_env.py); float32 observations then differ by at most a rounding.
OBS_TOLERANCE = dict(rtol=1e-6, atol=1e-6)
#: Rewards and float64 infos [their units].
VALUE_TOLERANCE = dict(rtol=0, atol=1e-8)


def _reference_envs(copies, **overrides):
    envs = [cable_comanip_env.parallel_env(info_format="numeric", **overrides) for _ in range(copies)]
    return envs, AdmittancePolicy(envs[0]).agents["master"]


def _slots(per_copy, slaves):
    return np.stack([[row[a] for a in slaves] for row in per_copy]).reshape(len(per_copy) * len(slaves), -1)


def _replay(team, copies, steps, mode, seed, bias=0.0, **overrides):
    slaves = cable_comanip_env.parallel_env(**team).possible_agents[1:]
    L = len(slaves)
    view = gym.make_vec("CableComanip/SlaveOnly-v0", num_envs=copies * L, autoreset_mode=mode, **team, **overrides)
    envs, master = _reference_envs(copies, **team, **overrides)
    counts = {"terminated": 0, "truncated": 0}
    try:
        assert view.num_envs == copies * L and view.copies == copies and view.slots_per_copy == L
        assert view.single_observation_space == envs[0].observation_space(slaves[0])
        observation, infos = view.reset(seed=seed)
        last = [env.reset(seed=seed + L * i)[0] for i, env in enumerate(envs)]
        np.testing.assert_allclose(observation, _slots(last, slaves), **OBS_TOLERANCE)
        pending = [False] * copies  # NEXT_STEP: the copies reset on this step
        rng = np.random.default_rng(seed)
        for t in range(steps):
            actions = (bias + 0.3 * rng.uniform(-1, 1, (copies * L, 3))).astype(np.float32)
            observation, reward, terminated, truncated, infos = view.step(actions)
            for i, env in enumerate(envs):
                rows = slice(L * i, L * i + L)
                if pending[i]:  # NEXT_STEP: the reset observation, reward 0, no flags, the action ignored
                    pending[i] = False
                    last[i], _ = env.reset()
                    np.testing.assert_allclose(observation[rows], _slots([last[i]], slaves), **OBS_TOLERANCE)
                    assert not reward[rows].any() and not terminated[rows].any() and not truncated[rows].any()
                    continue
                commands = {slave: actions[L * i + k] for k, slave in enumerate(slaves)}
                commands["master"] = master(last[i]["master"])
                obs, rewards, terms, truncs, env_infos = env.step(commands)
                want_reward = [rewards[a] for a in slaves]
                np.testing.assert_allclose(reward[rows], want_reward, **VALUE_TOLERANCE, err_msg=f"reward {t}")
                np.testing.assert_array_equal(terminated[rows], [terms[a] for a in slaves], err_msg=f"term {t}")
                np.testing.assert_array_equal(truncated[rows], [truncs[a] for a in slaves], err_msg=f"trunc {t}")
                done = terms["master"] or truncs["master"]
                # SAME_STEP: a done copy's infos are its new episode's; the old one's last are final_info
                step_infos = infos["final_info"] if done and mode is AutoresetMode.SAME_STEP else infos
                np.testing.assert_allclose(step_infos["load_position_error"][rows],
                                           [env_infos[a]["load_position_error"] for a in slaves], **VALUE_TOLERANCE)
                np.testing.assert_allclose(step_infos["cable_tensions"][rows, 0],
                                           [env_infos[a]["cable_tension"] for a in slaves], **VALUE_TOLERANCE)
                counts["terminated"] += int(terms["master"])
                counts["truncated"] += int(truncs["master"] and not terms["master"])
                if not done:
                    last[i] = obs
                    np.testing.assert_allclose(observation[rows], _slots([obs], slaves), **OBS_TOLERANCE)
                elif mode is AutoresetMode.SAME_STEP:  # the new episode's observation; the old one's last in final_obs
                    assert infos["_final_obs"][rows].all()
                    for k, slave in enumerate(slaves):
                        np.testing.assert_allclose(infos["final_obs"][L * i + k], obs[slave], **OBS_TOLERANCE)
                    last[i], _ = env.reset()
                    np.testing.assert_allclose(observation[rows], _slots([last[i]], slaves), **OBS_TOLERANCE)
                else:  # NEXT_STEP: the episode's last observation now, the reset on the next step
                    np.testing.assert_allclose(observation[rows], _slots([obs], slaves), **OBS_TOLERANCE)
                    pending[i] = True
        return counts
    finally:
        view.close()
        for env in envs:
            env.close()


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
@pytest.mark.parametrize("team", TEAMS, ids=["3-plate", "4-point"])
def test_every_slave_is_a_sub_environment_through_truncations(team, mode):
    counts = _replay(team, 2, 40, mode, 11, time_limit=0.3)
    assert counts["truncated"] >= 4 and counts["terminated"] == 0, counts


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_every_slave_is_a_sub_environment_through_terminations(mode):
    counts = _replay(TEAMS[0], 2, 150, mode, 3, bias=0.9, time_limit=20.0)  # the slaves fly off
    assert counts["terminated"] >= 1, counts


def test_gym_make_refuses_a_slave_learner_of_a_larger_team_and_names_make_vec():
    with pytest.raises(ValueError, match=r"gym.make_vec\(id, num_envs=2 \* copies"):
        gym.make("CableComanip/SlaveOnly-v0", **TEAMS[0])


@pytest.mark.parametrize("num_envs", [3, 1, 0, 2.0, True])
def test_a_number_of_sub_environments_that_is_not_whole_copies_is_refused(num_envs):
    with pytest.raises(ValueError, match="multiple of 2|num_envs"):
        gym.make_vec("CableComanip/SlaveOnly-v0", num_envs=num_envs, **TEAMS[0])


def test_a_given_batched_env_sets_the_copies():
    from cable_comanip_env.envs.batched import BatchedCableEnv
    from cable_comanip_env.envs.batched_views import BatchedSlaveOnlyView

    batched = BatchedCableEnv(3, **TEAMS[1])
    view = BatchedSlaveOnlyView(batched_env=batched)
    assert view.num_envs == 9 and view.learners == ("slave_1", "slave_2", "slave_3") and view.partners == ("master",)
    with pytest.raises(ValueError, match="3 copies x 3 sub-environments"):
        BatchedSlaveOnlyView(num_envs=3, batched_env=batched)
    view.close()


def test_the_master_only_view_flies_a_larger_team_with_baseline_slaves():
    """gym.make's MasterOnly view of a team of 3: the slaves on the baseline, each from its own
    observation; its batched view is the sync vector of single views."""
    env = gym.make("CableComanip/MasterOnly-v0", info_format="numeric", **TEAMS[0])
    twin = cable_comanip_env.parallel_env(info_format="numeric", **TEAMS[0])
    laws = AdmittancePolicy(twin).agents
    assert env.unwrapped.partners == ("slave_1", "slave_2")
    observation, _ = env.reset(seed=4)
    observations, _ = twin.reset(seed=4)
    np.testing.assert_array_equal(observation, observations["master"])
    batched = gym.make_vec("CableComanip/MasterOnly-v0", num_envs=2, autoreset_mode="same_step", **TEAMS[0])
    sync = gym.make_vec("CableComanip/MasterOnly-v0", num_envs=2, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, info_format="numeric", **TEAMS[0])
    got, want = batched.reset(seed=1)[0], sync.reset(seed=1)[0]
    np.testing.assert_allclose(got, want, **OBS_TOLERANCE)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-0.5, 0.5, 3).astype(np.float32)
        observation, reward, *_ = env.step(action)
        commands = {a: laws[a](observations[a]) for a in ("slave_1", "slave_2")}
        observations, rewards, *_ = twin.step({"master": action, **commands})
        np.testing.assert_array_equal(observation, observations["master"])
        assert reward == rewards["master"]
        actions = rng.uniform(-0.5, 0.5, (2, 3)).astype(np.float32)
        got, want = batched.step(actions), sync.step(actions)
        np.testing.assert_allclose(got[0], want[0], **OBS_TOLERANCE)
        np.testing.assert_allclose(got[1], want[1], **VALUE_TOLERANCE)
    for closing in (env, twin, batched, sync):
        closing.close()


def test_setting_the_partner_policy_gives_it_to_every_partner():
    view = gym.make("CableComanip/MasterOnly-v0", **TEAMS[0]).unwrapped
    still = lambda observation: np.zeros(3, np.float32)  # noqa: E731
    view.partner_policy = still
    assert view.partner_policies == {"slave_1": still, "slave_2": still} and view.partner_policy is still
    view.close()


def test_a_partner_policy_mapping_must_name_the_partners():
    with pytest.raises(ValueError, match="one policy per partner"):
        gym.make("CableComanip/MasterOnly-v0", partner_policy={"slave_1": lambda obs: np.zeros(3)}, **TEAMS[0])
    with pytest.raises(ValueError, match="not callable"):
        gym.make_vec("CableComanip/MasterOnly-v0", num_envs=1, partner_policy=3, **TEAMS[0])


def test_a_slave_only_learner_on_the_batched_env_gives_the_single_env_slots():
    """``make_vec_env`` of a slave-only learner on a team of 3: the batched adapter and the single
    env copies (``SharedPolicyVecEnv`` with the scripted master) give the same slots, seeds and
    normalised observations."""
    pytest.importorskip("stable_baselines3")
    from cable_comanip_env.learning.hyperparams import load_hyperparams
    from cable_comanip_env.learning.learner_envs import make_vec_env

    hyperparams = load_hyperparams("ppo", "slave-only")
    overrides = dict(TEAMS[0], time_limit=0.2)
    batched, _ = make_vec_env(hyperparams, overrides=overrides, seed=5, n_envs=2, vec_env="batched")
    dummy, _ = make_vec_env(hyperparams, overrides=overrides, seed=5, n_envs=2, vec_env="dummy")
    try:
        assert batched.num_envs == dummy.num_envs == 4
        np.testing.assert_allclose(batched.reset(), dummy.reset(), **OBS_TOLERANCE)
        rng = np.random.default_rng(2)
        ended = 0
        for t in range(25):  # through two truncations of every copy
            actions = rng.uniform(-1, 1, (4, 3)).astype(np.float32)
            batched.step_async(actions)
            dummy.step_async(actions)
            got, want = batched.step_wait(), dummy.step_wait()
            np.testing.assert_allclose(got[0], want[0], **OBS_TOLERANCE, err_msg=f"step {t}")
            np.testing.assert_allclose(got[1], want[1], rtol=1e-5, atol=1e-6, err_msg=f"step {t}")
            np.testing.assert_array_equal(got[2], want[2])
            for mine, theirs in zip(got[3], want[3]):
                assert mine.get("TimeLimit.truncated") == theirs.get("TimeLimit.truncated")
                if "terminal_observation" in theirs:
                    ended += 1
                    np.testing.assert_allclose(mine["terminal_observation"], theirs["terminal_observation"],
                                               **OBS_TOLERANCE)
        assert ended >= 8
    finally:
        batched.close()
        dummy.close()

"""AgileRL out of the box: IPPO on the shipped parallel env through AgileRL's own vector env.

The recipe of AgileRL's multi-agent docs (AsyncPettingZooVecEnv of parallel-env factories, an IPPO built from
the vector env's single spaces and agent ids, the on-policy collection loop of AgileRL's
``train_multi_agent_on_policy``), with no adapter in between: a few collection steps, one learning step.
Skipped without AgileRL (the ``agilerl`` extra, which cannot share a venv with the ``clients`` extra: AgileRL
pins tensordict==0.13.0 and pettingzoo<1.27, torchrl 0.15 needs tensordict>=0.15.2; see docs/distributed.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("agilerl")
torch = pytest.importorskip("torch")

from agilerl.algorithms import IPPO  # noqa: E402
from agilerl.vector.pz_async_vec_env import AsyncPettingZooVecEnv  # noqa: E402

import cable_comanip_env  # noqa: E402

pytestmark = pytest.mark.clients

NUM_ENVS = 2
LEARN_STEP = 32  # env steps (over all envs) per learning step
EPISODE = 10  # control steps: episodes end, and the vector env resets them, inside the rollout


def _factory():
    # A module-level function: the async vector env's worker processes receive it pickled.
    return cable_comanip_env.parallel_env(max_cycles=EPISODE)


@pytest.fixture
def vec_env():
    env = AsyncPettingZooVecEnv([_factory for _ in range(NUM_ENVS)])
    try:
        yield env
    finally:
        env.close()


def test_ippo_collects_and_learns(vec_env):
    torch.manual_seed(0)
    agent_ids = list(vec_env.agents)
    assert agent_ids == ["master", "slave"]
    assert [vec_env.single_observation_space(a).shape for a in agent_ids] == [(18,), (15,)]
    agent = IPPO(
        observation_spaces=[vec_env.single_observation_space(a) for a in agent_ids],
        action_spaces=[vec_env.single_action_space(a) for a in agent_ids],
        agent_ids=agent_ids, net_config={"encoder_config": {"hidden_size": [16]}},
        learn_step=LEARN_STEP, batch_size=16, update_epochs=1,
    )
    fields = ("states", "actions", "log_probs", "rewards", "dones", "values")
    rollout = {name: {a: [] for a in agent_ids} for name in fields}
    obs, info = vec_env.reset(seed=0)
    done = {a: np.zeros(NUM_ENVS) for a in agent_ids}
    finished = 0
    for _ in range(LEARN_STEP // NUM_ENVS):
        action, log_prob, _entropy, value = agent.get_action(obs=obs, infos=info)
        clipped = {a: np.clip(act, vec_env.single_action_space(a).low, vec_env.single_action_space(a).high)
                   for a, act in action.items()}
        next_obs, reward, terminated, truncated, info = vec_env.step(clipped)
        for a in agent_ids:
            assert next_obs[a].shape == (NUM_ENVS, vec_env.single_observation_space(a).shape[0])
            assert np.all(np.isfinite(reward[a]))
            for name, item in zip(fields, (obs, action, log_prob, reward, done, value)):
                rollout[name][a].append(item[a])
        done = {a: np.logical_or(terminated[a], truncated[a]).astype(np.float64) for a in agent_ids}
        finished += int(np.sum(done["master"]))
        obs = next_obs
    assert finished >= NUM_ENVS  # the time limit truncated episodes and the vector env went on with new ones

    before = {a: [p.detach().clone() for p in agent.actors[a].parameters()] for a in agent_ids}
    losses = agent.learn(tuple(rollout[name] for name in fields) + (next_obs, done))
    assert set(losses) == set(agent_ids) and all(math.isfinite(float(v)) for v in losses.values())
    for a in agent_ids:
        changed = any(not torch.equal(b, p) for b, p in zip(before[a], agent.actors[a].parameters()))
        assert changed, f"IPPO's learning step left the {a} actor unchanged"


def test_the_readme_recipe_steps():
    """The README's line: the env factory itself, twice, handed to AgileRL's vector env as is."""
    vec = AsyncPettingZooVecEnv([cable_comanip_env.parallel_env] * 2)
    try:
        obs, _ = vec.reset(seed=3)
        assert {a: o.shape for a, o in obs.items()} == {"master": (2, 18), "slave": (2, 15)}
        actions = {a: np.zeros((2, 3), dtype=np.float32) for a in vec.agents}
        _, reward, terminated, truncated, _ = vec.step(actions)
        assert all(np.all(np.isfinite(r)) and r.shape == (2,) for r in reward.values())
        assert not np.any(terminated["master"]) and not np.any(truncated["master"])
    finally:
        vec.close()

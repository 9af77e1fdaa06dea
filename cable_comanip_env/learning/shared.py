"""The shared decentralized learner: both robots run one policy on their own local observations.

:class:`SharedPolicyVecEnv` is an SB3 ``VecEnv`` over ``n`` copies of the parallel env in which
every robot of every copy is one slot (``num_envs = 2 n``, slot ``2 i`` the master of copy
``i``, slot ``2 i + 1`` its slave). Each slot observes :func:`shared_observation` of its own
robot's local observation only: the vector zero-padded to the largest agent's size (the slave
lacks ``target_position`` unless ``task.slave_knows_target_position``), then a one-hot role (master, slave)
``[is_master, is_slave]``. Nothing of the other robot or of the load enters it, so the learned
policy is communication-less; one network is trained on both roles' experience.

SB3 counts the slots' steps: ``total_timesteps`` are agent-steps, two per env step.

With ``with_state=True`` (the ``mappo`` learner, :mod:`cable_comanip_env.learning.centralized_critic`)
every slot's observation is followed by its copy's ``state()`` (clipped,
:func:`~cable_comanip_env.envs.shared_observations.critic_state`): the centralized critic's input in
training; the policy's actor reads only the first, local part. A done slot's
``terminal_observation`` carries the episode's last state, not the new episode's.

Written here rather than through SuperSuit's ``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1`` (which also works) to keep the agent id and padding explicit, to accept
SB3's ``seed=`` (SuperSuit's vector env fails on it) and to save its ~40 µs per step.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from cable_comanip_env.core.params import AGENTS
from cable_comanip_env.envs.shared_observations import critic_state, pad_and_tag, with_state_space
from cable_comanip_env.envs.shared_observations import shared_observation_space as shared_space


def shared_observation_space(parallel_env) -> spaces.Box:
    """The padded, role-tagged observation space of the shared policy (the env's own
    ``observation_format="shared"`` space, :mod:`cable_comanip_env.envs.shared_observations`), for
    the env's team of any size."""
    team = tuple(parallel_env.possible_agents)
    return shared_space({a: parallel_env.observation_space(a) for a in team}, team)


def shared_observation(observation: np.ndarray, agent: str, size: int) -> np.ndarray:
    """``observation`` zero-padded to ``size``, then the one-hot role of ``agent`` of the two-robot
    team (float32)."""
    return pad_and_tag(observation, AGENTS.index(agent), size)


class SharedPolicyVecEnv(VecEnv):
    """Every robot of ``len(env_fns)`` parallel envs as one slot of an SB3 ``VecEnv`` (N slots per
    env for a team of N: one policy flies every robot of its role).

    Args:
        env_fns: callables that each build one parallel env (possibly reward-wrapped).
        with_state: append the copy's clipped ``state()`` to every slot's observation (``mappo``).
        scripted: robots flown by a fixed policy each from its own observation (``agent ->
            observation -> action``), with no slot: the baseline master of a ``slave-only`` learner
            that flies every slave of a larger team. The slots are then the other robots', and their
            observations are the robots' local ones (no padding, no role: one role learns).

    Episodes end for every robot of a copy at once; that copy is then reset (no seed: its own
    generator continues) and the slot infos carry ``terminal_observation`` and
    ``TimeLimit.truncated``, as SB3's ``DummyVecEnv``. ``seed(s)`` (SB3's base class) seeds
    copy ``i`` with ``s + N i`` at the next reset: the seed of its master's slot.
    """

    def __init__(self, env_fns: Sequence[Callable[[], Any]], with_state: bool = False,
                 scripted: Optional[Mapping[str, Callable[[np.ndarray], np.ndarray]]] = None):
        if not env_fns:
            raise ValueError("SharedPolicyVecEnv needs at least one env")
        self.envs = [fn() for fn in env_fns]
        first = self.envs[0]
        self.scripted = dict(scripted or {})
        team = tuple(first.possible_agents)
        #: The robots with a slot, in robot order (robot 0 the master unless it is scripted).
        self.agents: Tuple[str, ...] = tuple(a for a in team if a not in self.scripted)
        self._team = team
        self.observation_size = max(first.observation_space(a).shape[0] for a in self.agents)
        if self.scripted:
            sizes = {first.observation_space(a).shape for a in self.agents}
            if len(sizes) != 1 or with_state:
                raise ValueError("robots learning beside scripted ones must share one observation layout "
                                 "(and no critic state)")
            observation_space = first.observation_space(self.agents[0])
        else:
            observation_space = shared_observation_space(first)
        self._last: List[Dict[str, np.ndarray]] = [{} for _ in self.envs]
        #: The state space appended to every slot's observation, or None (the plain shared learner).
        self.state_space: Optional[spaces.Box] = first.unwrapped.state_space if with_state else None
        if self.state_space is not None:
            observation_space = with_state_space(observation_space, self.state_space)
        action_space = first.action_space(self.agents[0])
        self.n_agents = len(self.agents)
        super().__init__(len(self.envs) * self.n_agents, observation_space, action_space)
        self._actions: Optional[np.ndarray] = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self):
        observations = []
        for i, env in enumerate(self.envs):
            slot = i * self.n_agents
            options = self._options[slot] or None
            obs, infos = env.reset(seed=self._seeds[slot], options=options)
            self._last[i] = obs
            for k, agent in enumerate(self.agents):
                self.reset_infos[slot + k] = infos[agent]
            observations.append(self._slots(obs, env))
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(observations)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        actions = self._actions
        if actions is None or actions.shape[0] != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions, got {None if actions is None else actions.shape}")
        observations, rewards, dones, slot_infos = [], [], [], []
        for i, env in enumerate(self.envs):
            slot = i * self.n_agents
            commands = {agent: actions[slot + k] for k, agent in enumerate(self.agents)}
            for agent, policy in self.scripted.items():
                commands[agent] = policy(self._last[i][agent])
            obs, reward, terminated, truncated, infos = env.step(commands)
            self._last[i] = obs
            stacked = self._slots(obs, env)  # before any reset: a terminal observation has the last state
            done = any(terminated.values()) or any(truncated.values())
            for k, agent in enumerate(self.agents):
                info = dict(infos[agent])
                info["TimeLimit.truncated"] = bool(truncated[agent]) and not bool(terminated[agent])
                if done:
                    info["terminal_observation"] = stacked[k]
                slot_infos.append(info)
                rewards.append(reward[agent])
                dones.append(done)
            if done:
                obs, infos = env.reset()
                self._last[i] = obs
                stacked = self._slots(obs, env)
                for k, agent in enumerate(self.agents):
                    self.reset_infos[slot + k] = infos[agent]
            observations.append(stacked)
        self._actions = None
        return (np.concatenate(observations), np.asarray(rewards, np.float32), np.asarray(dones, bool), slot_infos)

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        return [getattr(self.envs[i // self.n_agents], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for i in sorted({i // self.n_agents for i in self._get_indices(indices)}):
            setattr(self.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        return [getattr(self.envs[i // self.n_agents], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ internals
    def _slots(self, observations, env) -> np.ndarray:
        if self.scripted:
            return np.stack([np.asarray(observations[a], np.float32) for a in self.agents])
        slots = np.stack([pad_and_tag(observations[a], k, self.observation_size) for k, a in enumerate(self.agents)])
        if self.state_space is None:
            return slots
        state = critic_state(env.state(), self.state_space)
        return np.concatenate([slots, np.broadcast_to(state, (self.n_agents, state.shape[0]))], axis=1)

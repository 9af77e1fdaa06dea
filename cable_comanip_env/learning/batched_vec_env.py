"""SB3 ``VecEnv`` adapters over the batched env: the learners' vector envs without a Python loop over copies.

* :class:`BatchedViewVecEnv` wraps a batched view (:mod:`cable_comanip_env.envs.batched_views`:
  slave-only, master-only, centralized): ``num_envs = N`` copies, one slot each (a slave-only view
  of a team of R robots: R - 1 slots per copy, one per slave). It is what a ``DummyVecEnv`` of
  ``N`` single views gives, slot for slot (for R > 2, what ``SharedPolicyVecEnv(scripted=...)``
  gives).
* :class:`BatchedSharedVecEnv` is the shared decentralized learner over a batched env: one slot per
  robot, ``num_envs = 2 N``, slot ``2 i`` the master of copy ``i`` and slot ``2 i + 1`` its slave,
  observing :func:`~cable_comanip_env.learning.shared.shared_observation` of its own robot's local
  observation. It is what :class:`~cable_comanip_env.learning.shared.SharedPolicyVecEnv` gives.

SB3 semantics, as ``DummyVecEnv``: ``step_wait`` returns ``(observations, rewards float32, dones,
infos)``; a slot's info dict holds the scalar infos of its step (Python numbers; the step that ended
an episode reports that episode's last infos) and, where done, ``terminal_observation`` (the
episode's last observation) and ``TimeLimit.truncated``; the returned observation of a done slot is
the new episode's first. ``seed(s)`` seeds at the next reset: copy ``i`` with ``s + i``
(:class:`BatchedViewVecEnv`) or ``s + 2 i``, its master slot's seed (:class:`BatchedSharedVecEnv`,
the convention of ``SharedPolicyVecEnv``, so a run's seed means the same on either path).
``BatchedSharedVecEnv(env, with_state=True)`` is the ``mappo`` learner's: every slot's observation is
followed by its copy's clipped ``state()``, a done slot's ``terminal_observation`` by the episode's last
one (the batched env's ``final_state``), as ``SharedPolicyVecEnv(..., with_state=True)``.
``get_attr``/``set_attr``/``env_method`` reach the batched view or env (the same object for every slot).
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from cable_comanip_env.envs.batched import FINAL_INFO, FINAL_OBS, FINAL_STATE
from cable_comanip_env.envs.shared_observations import ROLES, critic_state, pad_and_tag, shared_observation_space
from cable_comanip_env.envs.shared_observations import with_state_space


def _slot_infos(info: Mapping[str, np.ndarray], n: int) -> List[Dict[str, Any]]:
    """One dict per row of `info` ({key: (n, ...) array}): Python scalars for (n,) arrays, row copies otherwise."""
    columns: Dict[str, List[Any]] = {}
    for key, value in info.items():
        if key.startswith("_") or key in (FINAL_OBS, FINAL_INFO, FINAL_STATE):
            continue
        array = np.asarray(value)
        columns[key] = array.tolist() if array.ndim == 1 else [row.copy() for row in array]
    return [{key: column[i] for key, column in columns.items()} for i in range(n)]


def _replace_rows(infos: List[Dict[str, Any]], final: Mapping[str, np.ndarray], rows: np.ndarray,
                  stride: int = 1, offset: int = 0) -> None:
    """The infos of the done copies `rows` (slots ``stride * row + offset``) from the final infos."""
    finals = _slot_infos(final, len(next(iter(final.values())))) if final else []
    for row in rows:
        infos[stride * int(row) + offset].update(finals[int(row)])


class BatchedViewVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a batched view: ``num_envs`` = its sub-environments (its copies, or
    one per slave and copy for a slave-only view of a larger team; copy ``i`` seeded with the
    seed of its first slot).

    Args:
        view: a :class:`~cable_comanip_env.envs.batched_views.BatchedSingleAgentView` or
            :class:`~cable_comanip_env.envs.batched_views.BatchedCentralizedView` built with
            ``autoreset_mode="same_step"`` (SB3's own convention; Gymnasium vector infos).

    Raises:
        ValueError: the view autoresets otherwise (the views' default is ``NEXT_STEP``).
    """

    def __init__(self, view: Any):
        if view.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise ValueError("BatchedViewVecEnv needs a view built with autoreset_mode='same_step' (SB3 resets on "
                             f"the step an episode ends), got {view.metadata.get('autoreset_mode')}")
        self.view = view
        super().__init__(view.num_envs, view.single_observation_space, view.single_action_space)
        self._actions: Optional[np.ndarray] = None

    def reset(self) -> np.ndarray:
        observations, infos = self.view.reset(seed=_copy_seeds(self._seeds, self.view.copies, self.view.slots_per_copy),
                                              options=_one_options(self._options))
        self.reset_infos = _slot_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return np.array(observations, np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        actions, self._actions = self._actions, None
        if actions is None:
            raise RuntimeError("step_wait() without step_async()")
        # SB3 hands (N,) rows of a flattened Box; the view wants (N, action_dim).
        observations, rewards, terminated, truncated, vector_infos = self.view.step(
            actions.reshape(self.num_envs, -1))
        done = terminated | truncated
        infos = _slot_infos(vector_infos, self.num_envs)
        rows = np.flatnonzero(done)
        if rows.size:
            self.reset_infos = list(self.reset_infos)
            for row, reset_info in zip(rows, _pick(infos, rows)):  # copies: the rows change below
                self.reset_infos[row] = reset_info
            _replace_rows(infos, _masked(vector_infos[FINAL_INFO]), rows)
            final_obs = vector_infos[FINAL_OBS]
            for row in rows:
                info = infos[row]
                info["terminal_observation"] = np.asarray(final_obs[row], np.float32)
        for i, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return np.array(observations, np.float32), np.asarray(rewards, np.float32), done.astype(bool), infos

    def close(self) -> None:
        self.view.close()

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        return [getattr(self.view, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.view, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        method = getattr(self.view, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [isinstance(self.view, wrapper_class) for _ in self._get_indices(indices)]


class BatchedSharedVecEnv(VecEnv):
    """Every robot of every copy of a batched env as one slot of an SB3 ``VecEnv``: ``num_envs = R C``
    for C copies of a team of R robots (one policy flies every robot of its role).

    Args:
        env: a :class:`~cable_comanip_env.envs.batched.BatchedCableEnv` (``observation_format``
            ``"local"`` or ``"shared"``) or a reward-wrapped one.
        with_state: append the copy's clipped ``state()`` to every slot's observation (``mappo``).
    """

    def __init__(self, env: Any, with_state: bool = False):
        self.env = env
        #: The team of every copy (robot 0 the master).
        self.agents: Tuple[str, ...] = tuple(env.possible_agents)
        self.n_agents = len(self.agents)
        self.copies = env.num_envs
        self._pad = getattr(env, "observation_format", "local") != "shared"
        local = {a: env.observation_space(a) for a in self.agents}
        if self._pad:
            self.observation_size = max(space.shape[0] for space in local.values())
            observation_space = shared_observation_space(local, self.agents)
        else:
            observation_space = local[self.agents[0]]
            self.observation_size = observation_space.shape[0] - ROLES
        #: The state space appended to every slot's observation, or None (the plain shared learner).
        self.state_space: Optional[spaces.Box] = env.state_space if with_state else None
        if self.state_space is not None:
            observation_space = with_state_space(observation_space, self.state_space)
        super().__init__(self.copies * self.n_agents, observation_space, env.action_space(self.agents[0]))
        self._actions: Optional[np.ndarray] = None

    def reset(self) -> np.ndarray:
        seeds = _copy_seeds(self._seeds, self.copies, self.n_agents)
        observations, infos = self.env.reset(seed=seeds, options=_one_options(self._options))
        self.reset_infos = self._interleave_infos(infos)
        self._reset_seeds()
        self._reset_options()
        return self._slots(observations, self._state())

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        actions, self._actions = self._actions, None
        if actions is None or actions.shape[0] != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions, got {None if actions is None else actions.shape}")
        actions = actions.reshape(self.num_envs, -1)
        observations, rewards, terminations, truncations, infos = self.env.step(
            {agent: actions[k::self.n_agents] for k, agent in enumerate(self.agents)})
        stacked = self._slots(observations, self._state())  # the new episodes' states where done
        terminated = np.logical_or.reduce([terminations[a] for a in self.agents])
        truncated = np.logical_or.reduce([truncations[a] for a in self.agents])
        done = terminated | truncated
        slot_infos = self._interleave_infos(infos)
        rows = np.flatnonzero(done)
        if rows.size:
            # The done slots' infos are the new episodes' reset infos until the final infos replace them.
            slots = [self.n_agents * int(row) + k for row in rows for k in range(self.n_agents)]
            self.reset_infos = list(self.reset_infos)
            for slot, reset_info in zip(slots, _pick(slot_infos, slots)):
                self.reset_infos[slot] = reset_info
            final_state = self._final_state(infos)
            for k, agent in enumerate(self.agents):
                _replace_rows(slot_infos, infos[agent][FINAL_INFO], rows, self.n_agents, k)
                final = self._with_state(self._format(np.asarray(infos[agent][FINAL_OBS]), agent), final_state)
                for row in rows:
                    slot_infos[self.n_agents * row + k]["terminal_observation"] = final[row].copy()
        for k, agent in enumerate(self.agents):
            flags = truncations[agent] & ~terminations[agent]
            for i in range(self.copies):
                slot_infos[self.n_agents * i + k]["TimeLimit.truncated"] = bool(flags[i])
        rewards_out = np.empty(self.num_envs, np.float32)
        for k, agent in enumerate(self.agents):
            rewards_out[k::self.n_agents] = rewards[agent]
        return stacked, rewards_out, np.repeat(done, self.n_agents), slot_infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        value = getattr(self.env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        method = getattr(self.env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [isinstance(self.env, wrapper_class) for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------ internals
    def _format(self, observations: np.ndarray, agent: str) -> np.ndarray:
        if not self._pad:
            return np.asarray(observations, np.float32)
        return pad_and_tag(observations, self.agents.index(agent), self.observation_size)

    def _slots(self, observations: Mapping[str, np.ndarray], state: Optional[np.ndarray]) -> np.ndarray:
        out = np.empty((self.num_envs, int(np.prod(self.observation_space.shape or (0,)))), np.float32)
        for k, agent in enumerate(self.agents):
            out[k::self.n_agents] = self._with_state(self._format(np.asarray(observations[agent]), agent), state)
        return out

    def _state(self) -> Optional[np.ndarray]:
        """Every copy's clipped ``state()`` (N, state_dim), or None without the critic's state."""
        if self.state_space is None:
            return None
        return critic_state(self.env.state(), self.state_space)

    def _final_state(self, infos: Mapping[str, Mapping[str, Any]]) -> Optional[np.ndarray]:
        """The clipped last ``state()`` rows of the episodes that just ended (valid on done rows), or None."""
        if self.state_space is None:
            return None
        return critic_state(infos[self.agents[0]][FINAL_STATE], self.state_space)

    def _with_state(self, slots: np.ndarray, state: Optional[np.ndarray]) -> np.ndarray:
        """(N, d) slot observations of one agent, followed by the copies' (N, state_dim) states when given."""
        return slots if state is None else np.concatenate([slots, state], axis=1)

    def _interleave_infos(self, infos: Mapping[str, Mapping[str, np.ndarray]]) -> List[Dict[str, Any]]:
        per_agent = [_slot_infos(infos[agent], self.copies) for agent in self.agents]
        return [per_agent[k][i] for i in range(self.copies) for k in range(self.n_agents)]


def _copy_seeds(seeds: Sequence[Optional[int]], copies: int, stride: int) -> Optional[List[int]]:
    """The copies' reset seeds from SB3's per-slot seeds (copy ``i``: slot ``stride * i``'s), or None."""
    picked = [seeds[stride * i] for i in range(copies)]
    if all(seed is None for seed in picked):
        return None
    if any(seed is None for seed in picked):
        raise ValueError("seed every copy or none: the batched env resets all copies at once")
    return [int(seed) for seed in picked]  # type: ignore[arg-type]


def _one_options(options: Sequence[Dict[str, Any]]) -> Optional[dict]:
    """The options of every slot, which must be the same (the batched env applies one to every copy)."""
    first = options[0] if options else {}
    if any(option != first for option in options):
        raise ValueError("set_options: the batched env applies one options dict to every copy; got different ones")
    return dict(first) or None


def _masked(final: Mapping[str, Any]) -> Dict[str, np.ndarray]:
    """Gymnasium's nested final_info without its ``_key`` masks."""
    return {key: value for key, value in final.items() if not key.startswith("_")}


def _pick(items: List[Dict[str, Any]], rows: Iterable[Any]) -> List[Dict[str, Any]]:
    """Copies of the dicts of `rows`."""
    return [dict(items[int(row)]) for row in rows]

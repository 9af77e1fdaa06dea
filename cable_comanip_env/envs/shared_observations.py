"""One observation size for every agent (``parallel_env(observation_format="shared")``).

Parameter-sharing clients (SuperSuit's ``pettingzoo_env_to_vec_env_v1``, RLlib's shared
policies) need every agent to have the same observation space, but the master observes 18
numbers and the paper's slave 15 (it does not know its target position). The shared format
gives each agent its own local observation zero-padded to the largest agent's size, then a
one-hot role (``[1, 0]`` for the master, ``[0, 1]`` for the slave, and for every slave of a
larger team): the slave's padding is zeros, so it learns nothing it should not know, a shared
policy can still tell the roles apart, and agents of the same role look alike, so one shared
policy runs on teams of any size. For two robots the role is the one-hot agent id. It is the
observation of the package's own shared learner (:mod:`cable_comanip_env.learning.shared`),
number for number.

Layout of a shared observation of ``size + 2`` numbers: the agent's local blocks at their usual
indices (``env.observation_layout(agent)``), zeros up to ``size``, then ``agent_id`` (the role).
"""

from __future__ import annotations

from typing import Dict, Mapping, Sequence, Tuple

import numpy as np
from gymnasium import spaces

#: The values of ``observation_format``.
OBSERVATION_FORMATS: Tuple[str, ...] = ("local", "shared")
#: The roles the one-hot tag tells apart: the master (robot 0) and the slaves.
ROLES = 2


def role_of(agent_index: int) -> int:
    """The role of agent number `agent_index`: 0 the master, 1 a slave."""
    return 0 if agent_index == 0 else 1


def shared_observation_space(local_spaces: Mapping[str, spaces.Box], agents: Sequence[str]) -> spaces.Box:
    """The one observation space of every agent: the union of the local bounds over the padded
    size (zero included: the padding), then the role tag in [0, 1]."""
    size = max(local_spaces[a].shape[0] for a in agents)
    low = np.zeros(size + ROLES, np.float32)
    high = np.zeros(size + ROLES, np.float32)
    for agent in agents:
        box = local_spaces[agent]
        n = box.shape[0]
        low[:n] = np.minimum(low[:n], box.low)
        high[:n] = np.maximum(high[:n], box.high)
    high[size:] = 1.0
    return spaces.Box(low, high, dtype=np.float32)


def pad_and_tag(observations, agent_index: int, size: int) -> np.ndarray:
    """Local observations (..., d) in the shared format, float32 (..., size + ROLES): zero-padded
    to `size`, then the one-hot role of agent number `agent_index` (:func:`role_of`). One
    observation (d,) or a batch (n, d) alike (the batched env, the shared learner's VecEnvs)."""
    observations = np.asarray(observations)
    out = np.zeros(observations.shape[:-1] + (size + ROLES,), np.float32)
    out[..., :observations.shape[-1]] = observations
    out[..., size + role_of(agent_index)] = 1.0
    return out


class SharedObservations:
    """Pads local observations into the shared format; one per env.

    Args:
        local_spaces: each agent's local observation space.
        agents: the agents, robot 0 (the master) first.
    """

    def __init__(self, local_spaces: Mapping[str, spaces.Box], agents: Sequence[str]):
        self.agents: Tuple[str, ...] = tuple(agents)
        #: The padded size of the local part (the largest agent's observation).
        self.size = max(local_spaces[a].shape[0] for a in self.agents)
        #: Every agent's observation space (one object, shared: clients compare them).
        self.space = shared_observation_space(local_spaces, self.agents)
        self._templates: Dict[str, np.ndarray] = {}
        for i, agent in enumerate(self.agents):
            template = np.zeros(self.size + ROLES, np.float32)
            template[self.size + role_of(i)] = 1.0
            self._templates[agent] = template

    def __call__(self, observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """New shared observations (float32) of the local ones."""
        out = {}
        for agent, observation in observations.items():
            padded = self._templates[agent].copy()
            padded[:observation.shape[0]] = observation
            out[agent] = padded
        return out

    def layout(self, local_layout: Mapping[str, slice]) -> Dict[str, slice]:
        """An agent's local layout plus ``agent_id`` (the role tag: the last :data:`ROLES` numbers)."""
        return {**local_layout, "agent_id": slice(self.size, self.size + ROLES)}


# ---------------------------------------------------------------------------- centralized critics
def with_state_space(space: spaces.Box, state_space: spaces.Box) -> spaces.Box:
    """`space` followed by `state_space` (the env's ``state()``): the training input of a
    centralized-critic learner (``mappo``), whose actor reads only the first part."""
    return spaces.Box(np.concatenate([space.low, state_space.low]).astype(np.float32),
                      np.concatenate([space.high, state_space.high]).astype(np.float32), dtype=np.float32)


def critic_state(state, state_space: spaces.Box) -> np.ndarray:
    """The env's ``state()`` (state_dim,) or (n, state_dim) as a critic sees it, float32: clipped to
    `state_space` (a termination's state may lie beyond the bounds, e.g. a cable over its breaking
    tension, as the centralized views clip it), non-finite entries of a diverged copy as 0 then clipped."""
    state = np.nan_to_num(np.asarray(state, np.float32), nan=0.0)
    return np.clip(state, state_space.low, state_space.high).astype(np.float32)

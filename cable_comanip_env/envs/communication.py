"""An opt-in communication channel: each robot also receives the other robots' observations.

The paper's robots never talk; this channel exists to measure what talking would buy. With
:class:`ObservationSharing` each agent's observation is its own local observation followed by
every other agent's (agent order), ``delay`` control steps old (zeros while the episode is younger
than the delay): a link that carries the partner's whole measured state and commands with a
latency of ``delay`` x the control period (0: the same step). A policy that acts on it is not
communication-less, and ``compare`` marks it so.

:class:`Channel` is the channel's state and arithmetic: the wrapper uses it in training and
:class:`~cable_comanip_env.learning.policies.LearnedPolicy` at execution, so both build the same
observations. Layout: the agent's own blocks, then ``<partner>.<block>`` for each of the partner's
(:meth:`ObservationSharing.observation_layout`).
"""

from __future__ import annotations

from collections import deque
from typing import Any, Deque, Dict, List, Mapping, Optional, Sequence

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from cable_comanip_env.core.validation import quote

#: The longest delay the channel models [control steps] (2 s at the default 50 Hz).
MAX_DELAY = 100


def check_delay(delay: Any) -> int:
    """`delay` as a whole number of control steps in 0..MAX_DELAY, or ValueError."""
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or not 0 <= int(delay) <= MAX_DELAY:
        raise ValueError(f"communication delay={quote(delay)} must be a whole number of control steps in "
                         f"0..{MAX_DELAY}")
    return int(delay)


class Channel:
    """Each agent's received observations: the others', `delay` steps old, zeros before that.

    Args:
        agents: the agents in order. sizes: each agent's own observation size. delay: [steps].
    """

    def __init__(self, agents: Sequence[str], sizes: Mapping[str, int], delay: int):
        self.agents = list(agents)
        self.sizes = dict(sizes)
        self.delay = check_delay(delay)
        self._sent: Deque[Dict[str, np.ndarray]] = deque(maxlen=self.delay + 1)

    def start(self) -> None:
        """A new episode: nothing sent yet."""
        self._sent.clear()

    def extend(self, observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
        """This step's local observations -> each agent's own followed by the others' delayed ones
        (float32, new arrays); the local ones are sent for the steps to come."""
        self._sent.append({a: np.array(observations[a], np.float32) for a in self.agents})
        received = self._sent[0] if len(self._sent) == self.delay + 1 else None
        out = {}
        for agent in observations:
            parts: List[np.ndarray] = [np.asarray(observations[agent], np.float32)]
            for other in self.agents:
                if other != agent:
                    parts.append(received[other] if received is not None else np.zeros(self.sizes[other], np.float32))
            out[agent] = np.concatenate(parts)
        return out


class ObservationSharing(BaseParallelWrapper):
    """The parallel env with the communication channel (see the module docstring).

    Args:
        env: the parallel env (``observation_format="local"``), possibly wrapped.
        delay: the channel's latency [control steps], 0..100.

    Raises:
        ValueError: a bad delay, an env whose observations are not local.
    """

    def __init__(self, env: Any, delay: int = 0):
        super().__init__(env)
        core = env.unwrapped
        if getattr(core, "observation_format", "local") != "local":
            raise ValueError("the communication channel extends the local observations (observation_format='local')")
        agents = list(core.possible_agents)
        local = {a: env.observation_space(a) for a in agents}
        self.channel = Channel(agents, {a: local[a].shape[0] for a in agents}, delay)
        self.delay = self.channel.delay
        self._spaces = {a: spaces.Box(np.concatenate([local[a].low] + [local[o].low for o in agents if o != a]),
                                      np.concatenate([local[a].high] + [local[o].high for o in agents if o != a]),
                                      dtype=np.float32) for a in agents}
        self._layouts = {}
        for agent in agents:
            layout = dict(core.observation_layout(agent))
            start = local[agent].shape[0]
            for other in agents:
                if other == agent:
                    continue
                for name, part in core.observation_layout(other).items():
                    layout[f"{other}.{name}"] = slice(start + part.start, start + part.stop)
                start += local[other].shape[0]
            self._layouts[agent] = layout

    def observation_space(self, agent: str) -> spaces.Box:
        return self._spaces[agent]

    def observation_layout(self, agent: str) -> Dict[str, slice]:
        """Name -> slice: the agent's own blocks, then ``<partner>.<block>``."""
        return dict(self._layouts[agent])

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self.channel.start()
        return self.channel.extend(observations), infos

    def step(self, actions: Mapping[str, Any]):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        return self.channel.extend(observations), rewards, terminations, truncations, infos

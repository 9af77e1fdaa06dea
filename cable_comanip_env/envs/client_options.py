"""The env constructor's keywords for MARL clients: ``info_format``, ``observation_format`` and
``max_cycles`` (PettingZoo's name for the episode length, in control steps).

``max_cycles=N`` sets ``task.time_limit = N * task.control_period`` (the control period of the
scenario with its overrides), so an episode is exactly N steps; it is refused together with a
``time_limit`` override (say one of them).
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from cable_comanip_env.core.config import load_config, overrides_to_tree
from cable_comanip_env.core.params import MAX_EPISODE_STEPS, MAX_TIME_LIMIT, EnvConfig
from cable_comanip_env.core.validation import quote


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``, else ValueError naming the keyword."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name}={str(value)[:60]!r}; expected one of {list(choices)}")
    return value


def check_max_cycles(max_cycles: Any) -> int:
    """A positive whole number of control steps, at most ``MAX_EPISODE_STEPS``, or ValueError."""
    if isinstance(max_cycles, (bool, np.bool_)) or not isinstance(max_cycles, (int, np.integer)):
        raise ValueError(f"max_cycles={str(max_cycles)[:60]!r} must be a whole number of control steps")
    steps = int(max_cycles)
    if not 1 <= steps <= MAX_EPISODE_STEPS:
        raise ValueError(f"max_cycles={steps} must lie in [1, {MAX_EPISODE_STEPS:.0e}] control steps")
    return steps


def load_env_config(scenario: Any, max_cycles: Optional[Any], overrides: Mapping[str, Any]) -> EnvConfig:
    """The env's config: the scenario with its overrides, and ``max_cycles`` as the time limit.

    Raises:
        ValueError: a bad ``max_cycles``, or ``max_cycles`` together with a ``time_limit``
            override; ConfigError: see :func:`~cable_comanip_env.core.config.load_config`.
    """
    if max_cycles is None:
        return load_config(scenario, **overrides)
    steps = check_max_cycles(max_cycles)
    if "time_limit" in overrides_to_tree(overrides).get("task", {}):
        raise ValueError(f"max_cycles={steps} and a time_limit override both set the episode length; pass one "
                         "(max_cycles counts control steps, time_limit seconds)")
    config = load_config(scenario, **overrides)
    period = config.task.control_period
    time_limit = steps * period
    if time_limit > MAX_TIME_LIMIT:
        raise ValueError(f"max_cycles={steps} control steps of {period:g} s last {time_limit:.3g} s; "
                         f"the time limit is at most {MAX_TIME_LIMIT:.0e} s")
    # N * T / T may round a hair above N, which the step count would round up: step down by ulps.
    for _ in range(8):
        candidate = load_config(config, time_limit=time_limit)
        if candidate.task.max_episode_steps <= steps:
            break
        time_limit = math.nextafter(time_limit, 0.0)
    if candidate.task.max_episode_steps != steps:  # pragma: no cover - float arithmetic has no such case
        raise ValueError(f"max_cycles={steps} has no time limit of whole control periods of {period:g} s")
    return candidate


def require_readable_infos(env: Any, user: str) -> None:
    """Refuse an env built with ``info_format="numeric"`` for a consumer that reads the readable
    infos (``termination_reason`` names, the ``reward_terms`` dict).

    Raises:
        ValueError: naming `user` and the fix.
    """
    core = getattr(env, "unwrapped", env)
    if getattr(core, "info_format", "readable") != "readable":
        raise ValueError(f"{user} reads the readable infos; build the env with info_format='readable' "
                         "(the default). info_format='numeric' is for clients that stack infos (TorchRL).")


def require_agent_keys(actions: Any, agents: Sequence[str], shape: str) -> None:
    """ValueError unless `actions` is a mapping with exactly the keys `agents` (`shape`: what one
    agent's action must be, for the message, e.g. ``"(3,)"``)."""
    if not isinstance(actions, Mapping):
        raise ValueError(f"actions must be a dict {{agent: array of shape {shape}}}, got {type(actions).__name__}")
    unknown = sorted(quote(a) for a in set(actions) - set(agents))
    missing = sorted(set(agents) - set(actions))
    if unknown or missing:
        raise ValueError(f"actions need exactly the agents {list(agents)}; missing {missing}, "
                         f"unknown [{', '.join(unknown)}]")

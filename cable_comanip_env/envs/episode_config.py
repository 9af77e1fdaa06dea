"""The scenario of the next episodes: what a training curriculum may change between episodes.

A curriculum (:mod:`cable_comanip_env.learning.curriculum`) trains on easier versions of the task
first. The env keeps its spaces, its physics and its episode length; only the fields in
:data:`EPISODE_FIELDS` of ``config.task`` may differ from the scenario the env was built with:
the start distribution (``task.initial_state``) and the internal force t_L (``task.internal_force``,
eq. 5, which the target's equilibrium, the pre-mission commands and the storage function depend on).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from cable_comanip_env.core.params import EnvConfig

#: The ``task`` fields an episode's config may change (``set_episode_config`` of the envs).
EPISODE_FIELDS = ("initial_state", "internal_force")


def check_episode_config(scenario: EnvConfig, config: Any) -> EnvConfig:
    """`config`, if it differs from `scenario` in :data:`EPISODE_FIELDS` of ``task`` only.

    Args:
        scenario: the config the env was built with.
        config: the config of the next episodes.

    Raises:
        ValueError: `config` is not an :class:`~cable_comanip_env.core.params.EnvConfig` or changes
            anything else (naming the fields that may change).
    """
    if not isinstance(config, EnvConfig):
        raise ValueError(f"an episode config must be an EnvConfig, got {type(config).__name__}")
    kept = {name: getattr(scenario.task, name) for name in EPISODE_FIELDS}
    if replace(config, task=replace(config.task, **kept)) != scenario:
        raise ValueError("an episode config may differ from the env's scenario only in "
                         f"{', '.join('task.' + name for name in EPISODE_FIELDS)}")
    return config

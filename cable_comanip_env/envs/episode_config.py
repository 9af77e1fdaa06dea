"""The scenario of the next episodes: what a training curriculum may change between episodes.

A curriculum (:mod:`cable_comanip_env.learning.curriculum`) trains on easier versions of the task
first. The env keeps its spaces, its physics and its episode length; only the fields in
:data:`EPISODE_FIELDS` of ``config.task`` may differ from the scenario the env was built with:
the start distribution (``task.initial_state``) and the internal force t_L (``task.internal_force``,
eq. 5, which the target's equilibrium, the pre-mission commands and the storage function depend on).

The scenario's ``randomization.internal_force_range`` draws t_L anew for every episode on top of that
config (:func:`draw_internal_force`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable, Tuple

import numpy as np

from cable_comanip_env.core.params import ConfigError, EnvConfig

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


def with_internal_force(config: EnvConfig, internal_force: float) -> EnvConfig:
    """`config` with ``task.internal_force`` = `internal_force` [N] (`config` itself if it has it).

    Raises:
        ConfigError: the config refuses that t_L (e.g. a start stretch beyond the cables' reach).
    """
    if internal_force == config.task.internal_force:
        return config
    return replace(config, task=replace(config.task, internal_force=float(internal_force)))


def check_internal_force_draws(config: EnvConfig, build_task: Callable[[EnvConfig], Any]) -> None:
    """Refuse a ``randomization.internal_force_range`` whose ends the config or the task refuses.

    `build_task` builds the task of a config (the env's ``task_class``): both ends are built once,
    when the env is built, so that a reset never fails on a drawn t_L. The checks that depend on
    t_L (the cables' start stretch, the target's equilibrium) are monotonic in |t_L| between the ends.

    Raises:
        ConfigError: naming the range and the end that fails.
    """
    bounds = config.randomization.internal_force_range
    if bounds is None:
        return
    for end in sorted(set(bounds)):
        try:
            build_task(with_internal_force(config, end))
        except ValueError as error:  # ConfigError is a ValueError
            raise ConfigError(f"randomization.internal_force_range={list(bounds)} [N]: the task at t_L = {end:g} N is "
                              f"refused: {str(error)[:300]}") from None


def draw_internal_force(base: Tuple[EnvConfig, Any], rng: np.random.Generator,
                        build_task: Callable[[EnvConfig], Any]) -> Tuple[EnvConfig, Any]:
    """The (config, task) of an episode that starts from `base` (the scenario's, or a curriculum
    stage's): `base` itself, or with its t_L drawn from U(low, high) of ``randomization.internal_force_range``
    (one ``rng.uniform`` draw, the episode's first; nothing is drawn when the range is unset)."""
    config = base[0]
    bounds = config.randomization.internal_force_range
    if bounds is None:
        return base
    episode = with_internal_force(config, float(rng.uniform(bounds[0], bounds[1])))
    return (episode, build_task(episode)) if episode is not config else base

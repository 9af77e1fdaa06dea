"""cable_comanip_env: communication-less cooperative aerial manipulation with cables.

A PettingZoo parallel environment (MuJoCo physics) of two aerial robots, a master and a slave,
carrying a beam hung from two elastic cables, after Tognon et al., "Aerial Co-Manipulation with
Cables: The Role of Internal Force for Equilibria, Stability, and Passivity", RA-L 2018.

    >>> import cable_comanip_env
    >>> env = cable_comanip_env.parallel_env(internal_force=1.5)
    >>> observations, infos = env.reset(seed=0)

Many copies at once, stepped in one MuJoCo call, with arrays in and out
(:mod:`cable_comanip_env.envs.batched`)::

    >>> batch = cable_comanip_env.batched_env(64)
    >>> observations, infos = batch.reset(seed=0)   # observations["slave"].shape == (64, 15)

Importing the package registers the Gymnasium views :data:`GYM_IDS`
(``CableComanip/SlaveOnly-v0``, ``MasterOnly-v0``, ``Centralized-v0``; see
:mod:`cable_comanip_env.envs.views`). Reward wrappers: :mod:`cable_comanip_env.reward_wrappers`;
learning with SB3: :mod:`cable_comanip_env.learning`; the comparison with the baseline:
:mod:`cable_comanip_env.tools.compare`.
"""

from __future__ import annotations

from typing import Any, Optional

from pettingzoo.utils.conversions import parallel_to_aec

from cable_comanip_env._version import __version__
from cable_comanip_env.core.config import available_scenarios, load_config
from cable_comanip_env.envs.batched import BatchedCableEnv, batched_env
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.core.params import AGENTS, ConfigError, EnvConfig
from cable_comanip_env.envs.registration import GYM_IDS, register_envs
from cable_comanip_env.task.termination import TERMINATION_REASONS

register_envs()

raw_env = CableComanipEnv


def parallel_env(scenario: Any = "paper_regulation", render_mode=None, info_format: str = "readable",
                 observation_format: str = "local", max_cycles: Optional[int] = None,
                 **overrides: Any) -> CableComanipEnv:
    """The PettingZoo parallel env; see :class:`CableComanipEnv` for the card and arguments.

    ``info_format="numeric"`` (infos of numbers only, for TorchRL), ``observation_format="shared"``
    (one observation space for both agents, for SuperSuit/parameter sharing) and ``max_cycles``
    (the episode length in steps, PettingZoo's name) are for MARL clients; see the README's Clients.
    """
    return CableComanipEnv(scenario, render_mode=render_mode, info_format=info_format,
                           observation_format=observation_format, max_cycles=max_cycles, **overrides)


def env(scenario: Any = "paper_regulation", render_mode=None, info_format: str = "readable",
        observation_format: str = "local", max_cycles: Optional[int] = None, **overrides: Any):
    """The AEC version, through PettingZoo's ``parallel_to_aec`` converter (arguments as :func:`parallel_env`)."""
    return parallel_to_aec(parallel_env(scenario, render_mode=render_mode, info_format=info_format,
                                        observation_format=observation_format, max_cycles=max_cycles, **overrides))


__all__ = ["AGENTS", "GYM_IDS", "TERMINATION_REASONS", "BatchedCableEnv", "CableComanipEnv", "ConfigError", "EnvConfig",
           "available_scenarios", "batched_env", "env", "load_config", "parallel_env", "raw_env", "__version__"]

"""The SB3 algorithms ``cable-comanip train`` offers, by name."""

from __future__ import annotations

from typing import Dict, Type

from cable_comanip_env.core.validation import quote
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.learning import require_sb3

#: name -> class name in Stable-Baselines3; each has a shipped configs/hyperparams/<name>.yaml.
ALGORITHMS: Dict[str, str] = {"ppo": "PPO", "sac": "SAC"}


def algorithm_class(name: str) -> Type:
    """The SB3 class of `name` (``ppo``, ``sac``, ...).

    Raises:
        ConfigError: unknown name.
        ImportError: Stable-Baselines3 missing (with the install hint).
    """
    if name not in ALGORITHMS:
        raise ConfigError(f"unknown algo {quote(name)}; expected one of {list(ALGORITHMS)}")
    require_sb3()
    # Stable-Baselines3 is optional (the train extra); the CLI imports this module without it.
    import stable_baselines3

    return getattr(stable_baselines3, ALGORITHMS[name])

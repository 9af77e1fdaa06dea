"""The reward wrappers' public import path: see :mod:`cable_comanip_env.envs.reward_wrappers`."""

from cable_comanip_env.envs.reward_wrappers import *  # noqa: F401,F403
from cable_comanip_env.envs.reward_wrappers import __all__  # noqa: F401

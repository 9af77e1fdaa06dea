"""BenchMARL tasks' public import path: see :mod:`cable_comanip_env.envs.benchmarl_task`.

Needs the ``benchmarl`` extra (``pip install "cable-comanip-env[benchmarl]"``); without it, importing
this module raises an ImportError that says so.
"""

from cable_comanip_env.envs.benchmarl_task import *  # noqa: F401,F403
from cable_comanip_env.envs.benchmarl_task import __all__  # noqa: F401

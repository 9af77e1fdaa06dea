"""The Gymnasium ids of the views, registered on ``import cable_comanip_env``.

``gym.make("cable_comanip_env:CableComanip/SlaveOnly-v0", **overrides)`` works without a prior
import (Gymnasium imports the module before the colon). The episode length has one owner, the
scenario's ``task.time_limit``: the parallel env truncates there, so the ids are registered
without a ``TimeLimit`` wrapper (``max_episode_steps=None``) and ``gym.make(id, time_limit=60.0)``
runs 60 s. The number of control steps of an episode is ``env.unwrapped.max_episode_steps``.

Each id also has a ``vector_entry_point``, the batched view of :mod:`cable_comanip_env.envs.batched_views`:
``gym.make_vec(id, num_envs=8, **overrides)`` steps the 8 copies together on the batched env
(numeric infos; Gymnasium's ``NEXT_STEP`` autoreset by default, ``autoreset_mode="same_step"`` for
``SAME_STEP``), copy ``i`` as ``gym.make(id, info_format="numeric", **overrides)`` reset with seed ``s + i``.
"""

from __future__ import annotations

from typing import Dict

import gymnasium as gym

#: Gymnasium id -> entry point.
GYM_IDS: Dict[str, str] = {
    "CableComanip/SlaveOnly-v0": "cable_comanip_env.envs.views:SlaveOnlyView",
    "CableComanip/MasterOnly-v0": "cable_comanip_env.envs.views:MasterOnlyView",
    "CableComanip/Centralized-v0": "cable_comanip_env.envs.views:CentralizedView",
}
#: Gymnasium id -> vector entry point (the batched view).
VECTOR_ENTRY_POINTS: Dict[str, str] = {
    "CableComanip/SlaveOnly-v0": "cable_comanip_env.envs.batched_views:BatchedSlaveOnlyView",
    "CableComanip/MasterOnly-v0": "cable_comanip_env.envs.batched_views:BatchedMasterOnlyView",
    "CableComanip/Centralized-v0": "cable_comanip_env.envs.batched_views:BatchedCentralizedView",
}


def register_envs() -> None:
    """Register the Gymnasium ids (idempotent)."""
    for env_id, entry_point in GYM_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, vector_entry_point=VECTOR_ENTRY_POINTS[env_id],
                         max_episode_steps=None)

"""The SB3 callback that moves the training envs along a curriculum (:mod:`cable_comanip_env.learning.curriculum`).

Before every rollout (SB3's ``on_rollout_start``, for PPO and SAC alike) the callback computes the
stage at the fraction of the budget trained so far and, when it changed, hands its config to every
training env's ``set_episode_config``: the parallel envs of a loop vec env (``DummyVecEnv``,
``SharedPolicyVecEnv``) or the one batched env of a batched vec env. Each env starts its next
episode (a reset or the batched env's autoreset) with it; no running episode changes.
:func:`apply_stage` applies a stage at once, which :func:`~cable_comanip_env.learning.train.train`
does with the first stage before SB3's first reset.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.envs.batched import BatchedCableEnv
from cable_comanip_env.learning.batched_vec_env import BatchedSharedVecEnv, BatchedViewVecEnv
from cable_comanip_env.learning.curriculum import Curriculum, stage_config
from cable_comanip_env.learning.shared import SharedPolicyVecEnv


def episode_envs(vec_env: VecEnv) -> List[Any]:
    """The envs under a learner's vector env that start its episodes: each has ``set_episode_config``.

    Raises:
        TypeError: a vector env this package does not build.
    """
    while isinstance(vec_env, VecEnvWrapper):  # VecNormalize, VecFrameStack, VecMonitor
        vec_env = vec_env.venv
    if isinstance(vec_env, BatchedViewVecEnv):
        return [_batched_core(vec_env.view.batched_env)]
    if isinstance(vec_env, BatchedSharedVecEnv):
        return [_batched_core(vec_env.env)]
    if isinstance(vec_env, SharedPolicyVecEnv):
        return [env.unwrapped for env in vec_env.envs]
    if isinstance(vec_env, DummyVecEnv):
        # Monitor(view).unwrapped is the Gymnasium view; its parallel env (reward-wrapped) starts the episodes.
        views: List[Any] = [env.unwrapped for env in vec_env.envs]
        return [view.parallel_env.unwrapped for view in views]
    raise TypeError(f"a curriculum cannot reach the envs of a {type(vec_env).__name__}")


def _batched_core(env: Any) -> BatchedCableEnv:
    """The batched env under its reward wrappers and residual actions (each holds the next as ``env``)."""
    while not isinstance(env, BatchedCableEnv):
        env = env.env
    return env


def apply_stage(vec_env: VecEnv, config: EnvConfig) -> None:
    """Every training env under `vec_env` starts its next episode with `config`."""
    for env in episode_envs(vec_env):
        env.set_episode_config(config)


class CurriculumCallback(BaseCallback):
    """Apply `curriculum`'s stage before every rollout; record the stages reached.

    Args:
        curriculum: the schedules.
        config: the scenario trained on (its final stage).
        total_timesteps: the training budget (SB3 timesteps) the fractions refer to.
    """

    def __init__(self, curriculum: Curriculum, config: EnvConfig, total_timesteps: int):
        super().__init__()
        self.curriculum, self.config, self.total_timesteps = curriculum, config, total_timesteps
        self.stage: Optional[Dict[str, float]] = None
        self.fraction = 0.0
        self.updates = 0
        self.final_at: Optional[int] = None

    def start(self, vec_env: VecEnv) -> None:
        """Apply the first stage to `vec_env` now (before SB3's first reset)."""
        self._move(vec_env, 0.0, 0, log=False)  # no model (and logger) yet

    def _on_rollout_start(self) -> None:
        self._move(self.training_env, self.num_timesteps / self.total_timesteps, self.num_timesteps)

    def _on_step(self) -> bool:
        return True

    def _move(self, vec_env: VecEnv, fraction: float, timesteps: int, log: bool = True) -> None:
        stage = self.curriculum.stage(fraction)
        self.fraction = min(max(fraction, 0.0), 1.0)
        if stage == self.stage:
            return
        apply_stage(vec_env, stage_config(self.config, stage))
        self.stage = stage
        self.updates += 1
        if stage == self.curriculum.final_stage() and self.final_at is None:
            self.final_at = timesteps
        if log:
            for name, value in stage.items():
                self.logger.record(f"curriculum/{name}", value)

    def record(self) -> Dict[str, Any]:
        """What ``metadata.json`` keeps: the schedule, the last stage applied, at which fraction of the
        budget, whether it is the final (the scenario's own) task and from which timestep on."""
        return {"schedule": self.curriculum.to_dict(), "stage": dict(self.stage or {}), "fraction": self.fraction,
                "final": self.stage == self.curriculum.final_stage(), "final_from_timestep": self.final_at,
                "stage_updates": self.updates}

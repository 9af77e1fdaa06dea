"""BenchMARL tasks on the parallel env (public path: :mod:`cable_comanip_env.benchmarl`).

:class:`CableComanipTask` has one member per shipped scenario (``PAPER_REGULATION``, ``PAPER_NOISE``,
``PAPER_TRANSPORT``); ``CableComanipTask.PAPER_REGULATION.get_task()`` is the :class:`CableComanipClass`
that a BenchMARL ``Experiment`` takes::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from cable_comanip_env.benchmarl import CableComanipTask

    task = CableComanipTask.PAPER_REGULATION.get_task({"max_cycles": 500})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=MlpConfig.get_from_yaml(),
               seed=0, config=ExperimentConfig.get_from_yaml()).run()

Each env is TorchRL's ``PettingZooWrapper`` over :func:`cable_comanip_env.parallel_env` with numeric
infos (``(group, "info")``) and the global state (``"state"``, ``env.state()``, which MAPPO's critic
reads; the agents' observations stay local). Groups: one per agent (``master``, ``slave``: own
policies, own observation sizes 18 and 15) by default; ``one_group=True`` puts both in the group
``robots`` on the shared observations (20 each, a one-hot role last) for parameter sharing.
Actions are continuous only (``Box(-1, 1, (3,))`` per agent). BenchMARL steps the copies of a
non-vectorized env in a ``SerialEnv`` (or ``ParallelEnv``); each copy made by one env function is
seeded ``seed + k`` (its k-th env), so the copies start from different poses.

The task config (a dict; :data:`DEFAULT_CONFIG`, every key optional):

``max_cycles``
    the episode length in control steps (0.02 s each), or None for the scenario's time limit
    (2000 steps for the regulation, 3000 for the transport); also BenchMARL's ``max_steps``.
``one_group``
    both agents in one group ``robots`` on shared observations (default False: a group per agent).
``overrides``
    keyword overrides of the scenario, as :func:`cable_comanip_env.parallel_env` takes them
    (``{"internal_force": 0.0}``, ``{"robot_model": "quadrotor"}``), and the env's rendering keywords
    :data:`ENV_KEYWORDS` (``{"camera": "side"}`` for BenchMARL's evaluation videos).

This is BenchMARL's Python API; its Hydra command line (``benchmarl/run.py task=...``) knows only the
tasks of BenchMARL's own config folder.
"""

from __future__ import annotations

import itertools
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

try:
    import torch
    from benchmarl.environments.common import Task, TaskClass
    from tensordict import TensorDictBase
    from torchrl.data import Composite
    from torchrl.envs import EnvBase
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
except ImportError as error:  # the optional extra is missing
    raise ImportError(
        f"cable_comanip_env.benchmarl needs BenchMARL ({error}); install it with "
        'pip install "cable-comanip-env[benchmarl]" (with a constraints file pinning the torch you have, '
        "e.g. -c c.txt with c.txt holding torch==2.13.0, or pip may replace a CPU-only torch)") from error

from cable_comanip_env.core.config import available_scenarios, read_yaml
from cable_comanip_env.core.params import AGENTS
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.client_options import check_max_cycles, load_env_config
from cable_comanip_env.envs.parallel import CableComanipEnv

#: The task config's keys and their defaults (see the module docstring).
DEFAULT_CONFIG: Dict[str, Any] = {"max_cycles": None, "one_group": False, "overrides": {}}
#: The group of both agents with ``one_group=True``.
ONE_GROUP = "robots"
#: The env's own keywords, which the task sets: not scenario overrides.
_TASK_KEYWORDS = ("scenario", "render_mode", "info_format", "observation_format", "max_cycles")
#: The env constructor's keywords that ``overrides`` may hold beside the scenario's fields.
ENV_KEYWORDS = ("render_width", "render_height", "camera", "task_class")


def _split(overrides: Mapping[str, Any]) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """(the env constructor's keywords, the scenario's overrides) of ``overrides``."""
    return ({k: v for k, v in overrides.items() if k in ENV_KEYWORDS},
            {k: v for k, v in overrides.items() if k not in ENV_KEYWORDS})


def check_task_config(config: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """The task config with its defaults filled in.

    Raises:
        ValueError: an unknown key, a ``max_cycles`` that is not a whole number of steps from 1 on,
            a non-bool ``one_group``, ``overrides`` that is not a mapping or that sets one of the
            env keywords the task owns (``info_format``, ``observation_format``, ``render_mode``,
            ``max_cycles``, ``scenario``).
    """
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        raise ValueError(f"the task config must be a mapping with keys {sorted(DEFAULT_CONFIG)}, "
                         f"got {type(config).__name__}")
    unknown = sorted(quote(key) for key in config if key not in DEFAULT_CONFIG)
    if unknown:
        raise ValueError(f"unknown task config keys [{', '.join(unknown)}]; expected some of {sorted(DEFAULT_CONFIG)} "
                         "(scenario fields go into 'overrides')")
    settings = {**DEFAULT_CONFIG, **config}
    if settings["max_cycles"] is not None:
        settings["max_cycles"] = check_max_cycles(settings["max_cycles"])
    if not isinstance(settings["one_group"], bool):
        raise ValueError(f"one_group={quote(settings['one_group'])}; expected True or False")
    overrides = settings["overrides"]
    if not isinstance(overrides, Mapping):
        raise ValueError(f"overrides={quote(overrides)}; expected a mapping of scenario overrides "
                         "(e.g. {'internal_force': 0.0})")
    owned = sorted(key for key in overrides if key in _TASK_KEYWORDS)
    if owned:
        raise ValueError(f"overrides may not set {owned}: the task sets them (the episode length is the task "
                         "config's max_cycles)")
    settings["overrides"] = dict(overrides)
    return settings


class CableComanipClass(TaskClass):
    """The BenchMARL task of one scenario (``name``: the :class:`CableComanipTask` member's name).

    Args:
        name: ``PAPER_REGULATION``, ``PAPER_NOISE`` or ``PAPER_TRANSPORT`` (the scenario, upper case).
        config: the task config (:func:`check_task_config`); the scenario, its overrides and the env
            keywords are checked here (an env is built once), so a bad field fails before any experiment.

    Raises:
        ValueError: an unknown scenario, or a bad config (ConfigError, a ValueError, for a bad override).
    """

    def __init__(self, name: str, config: Optional[Dict[str, Any]]):
        super().__init__(name, check_task_config(config))
        if self.scenario not in available_scenarios():
            raise ValueError(f"task {quote(name)} names no shipped scenario; expected one of "
                             f"{[s.upper() for s in available_scenarios()]}")
        self.make_parallel_env().close()  # the scenario, its overrides and the env keywords, checked now

    @property
    def scenario(self) -> str:
        """The shipped scenario of this task (its name in lower case)."""
        return self.name.lower()

    def _settings(self) -> Dict[str, Any]:
        # BenchMARL lets users edit task.config after get_task(): check it again where it is used.
        return check_task_config(self.config)

    def max_episode_steps(self) -> int:
        """Control steps of an episode: ``max_cycles``, or the scenario's time limit over its period."""
        settings = self._settings()
        _, overrides = _split(settings["overrides"])
        return load_env_config(self.scenario, settings["max_cycles"], overrides).task.max_episode_steps

    def make_parallel_env(self) -> CableComanipEnv:
        """The parallel env a TorchRL env of this task wraps (numeric infos; rendering on request)."""
        settings = self._settings()
        env_keywords, overrides = _split(settings["overrides"])
        return CableComanipEnv(self.scenario, render_mode="rgb_array", info_format="numeric",
                               observation_format="shared" if settings["one_group"] else "local",
                               max_cycles=settings["max_cycles"], **env_keywords, **overrides)

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: Optional[int],
                    device: Any) -> Callable[[], EnvBase]:
        """A function making one TorchRL env (``num_envs`` is BenchMARL's to batch; actions are
        continuous whatever ``continuous_actions``). Its k-th env is seeded ``seed + k``."""
        self._settings()
        seeds = itertools.count(seed) if seed is not None else None
        group_map = self.group_map(None)

        def make() -> EnvBase:
            return PettingZooWrapper(env=self.make_parallel_env(), return_state=True, group_map=group_map,
                                     categorical_actions=True, seed=None if seeds is None else next(seeds),
                                     device=device)

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def max_steps(self, env: Any) -> int:
        """BenchMARL's evaluation rollout length: one whole episode."""
        return self.max_episode_steps()

    def has_render(self, env: Any) -> bool:
        """Frames come from ``render_mode="rgb_array"`` (headless: ``MUJOCO_GL=egl``); BenchMARL draws
        them during evaluation when its ``render`` option is on."""
        return True

    def group_map(self, env: Any) -> Dict[str, List[str]]:
        """A group per agent, or both in :data:`ONE_GROUP` with ``one_group=True``."""
        agents = list(getattr(env, "possible_agents", None) or AGENTS)
        if self._settings()["one_group"]:
            return {ONE_GROUP: agents}
        return {agent: [agent] for agent in agents}

    def _group_entries(self, env: EnvBase, key: str) -> Composite:
        # The env's observation spec with only `key` left in each group (no state).
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for entry in list(spec[group].keys()):
                if entry != key:
                    del spec[group][entry]
            if spec[group].is_empty():
                del spec[group]
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        """``(group, "observation")`` per group: each agent's local (or shared) observation."""
        return self._group_entries(env, "observation")

    def info_spec(self, env: EnvBase) -> Optional[Composite]:
        """``(group, "info")`` per group: the numeric infos (task metrics, ``reward_term_*``)."""
        return self._group_entries(env, "info")

    def state_spec(self, env: EnvBase) -> Optional[Composite]:
        """``"state"``: ``env.state()``, the load, both robots and the target (for centralized critics)."""
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        """``(group, "action")`` per group: each agent's ``Box(-1, 1, (3,))``."""
        return env.full_action_spec

    def action_mask_spec(self, env: EnvBase) -> Optional[Composite]:
        """None: every action is always allowed."""
        return None

    @staticmethod
    def env_name() -> str:
        return "cable_comanip"

    @staticmethod
    def log_info(batch: TensorDictBase) -> Dict[str, float]:
        """The task metrics at the episode ends of a collected batch (none if no episode ended):
        ``collection/success_rate`` and ``collection/final_load_position_error`` [m]."""
        done = batch.get(("next", "done"), None)
        if done is None or not bool(done.any()):
            return {}
        for group, entries in batch.get("next").items():
            info = entries.get("info", None) if isinstance(entries, TensorDictBase) else None
            if not isinstance(info, TensorDictBase) or "is_success" not in info.keys():
                continue
            ended = done.reshape(done.shape[:-1])  # (..., 1) -> the batch's shape
            # the team metrics are the same for every agent of the group: take the first
            success = info.get("is_success")[..., 0].reshape(ended.shape)[ended]
            error = info.get("load_position_error")[..., 0].reshape(ended.shape)[ended]
            return {"collection/success_rate": float(success.to(torch.float64).mean()),
                    "collection/final_load_position_error": float(error.to(torch.float64).mean())}
        return {}


class CableComanipTask(Task):
    """The BenchMARL tasks, one per shipped scenario; ``get_task(config)`` gives the :class:`CableComanipClass`.

    ``get_task()`` (or ``get_from_yaml()``) without a config uses :data:`DEFAULT_CONFIG`;
    ``get_from_yaml(path)`` reads the task config from a YAML file of your own.
    """

    PAPER_REGULATION = None
    PAPER_NOISE = None
    PAPER_TRANSPORT = None

    @staticmethod
    def associated_class():
        return CableComanipClass

    def get_from_yaml(self, path: Optional[str] = None) -> TaskClass:
        """The task with the config of the YAML file at `path` (a mapping of the config's keys), or
        with the defaults (path None: the package ships no BenchMARL config folder)."""
        config: Dict[str, Any] = {} if path is None else read_yaml(path)
        return self.get_task(config=dict(config))


__all__ = ["DEFAULT_CONFIG", "ENV_KEYWORDS", "ONE_GROUP", "CableComanipClass", "CableComanipTask", "check_task_config"]

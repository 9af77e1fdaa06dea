"""RL-Zoo style hyperparameter files (``configs/hyperparams/<algo>.yaml``), strictly read.

A file maps a learner name (``slave-only``, ``master-only``, ``centralized``, ``shared``) to
its entry; YAML anchors share a ``default``. An entry's own keys are in :data:`ENTRY_KEYS`;
every other key is a keyword of the SB3 algorithm's constructor and is checked against its
signature (a misspelt key is an error that suggests the closest name).
"""

from __future__ import annotations

import copy
import difflib
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Union

from cable_comanip_env.core.config import read_yaml, scenario_directories
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.learning.algorithms import algorithm_class

#: Learner names, as ``cable-comanip train --env`` takes them.
ENV_KINDS = ("slave-only", "master-only", "centralized", "shared")
#: Keys of an entry that are not algorithm keywords.
ENTRY_KEYS = ("n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs", "env_kwargs", "reward", "eval")
#: Keys of the ``reward`` section, in the order the wrappers are applied.
REWARD_KEYS = ("weighted_terms", "potential_shaping", "alive_bonus", "success_bonus", "termination_penalty")
EVAL_KEYS = ("freq", "episodes")
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


@dataclass
class Hyperparams:
    """One learner's entry of a hyperparameter file.

    Attributes:
        algo: ``ppo`` or ``sac``.
        env_kind: one of :data:`ENV_KINDS`.
        n_envs: env copies in the vector env (``shared``: parallel-env copies, two slots each).
        n_timesteps: default training budget (SB3 timesteps; agent-steps for ``shared``).
        normalize: ``VecNormalize`` keyword arguments, or None for no normalisation.
        policy: SB3 policy name (``MlpPolicy``).
        policy_kwargs: SB3 ``policy_kwargs`` (``activation_fn`` as a name).
        algo_kwargs: the remaining keywords of the SB3 algorithm (``gamma``, ``n_steps``, ...).
        env_kwargs: config overrides applied to the scenario for training and evaluation.
        reward: reward wrapper specs, ``{wrapper name: keyword arguments}``.
        eval_freq: periodic evaluation every this many SB3 timesteps (0: never).
        eval_episodes: episodes per periodic evaluation.
        source: the file it came from.
    """

    algo: str
    env_kind: str
    n_envs: int = 8
    n_timesteps: int = 1_000_000
    normalize: Optional[Dict[str, Any]] = None
    policy: str = "MlpPolicy"
    policy_kwargs: Dict[str, Any] = field(default_factory=dict)
    algo_kwargs: Dict[str, Any] = field(default_factory=dict)
    env_kwargs: Dict[str, Any] = field(default_factory=dict)
    reward: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    eval_freq: int = 0
    eval_episodes: int = 5
    source: str = ""

    @property
    def gamma(self) -> float:
        """The learner's discount (the algorithm's default 0.99 when the file leaves it out)."""
        return float(self.algo_kwargs.get("gamma", 0.99))

    def to_dict(self) -> Dict[str, Any]:
        """The entry as written to a run's ``train.yaml`` (reloadable with :func:`entry_from_dict`)."""
        return {"n_envs": self.n_envs, "n_timesteps": self.n_timesteps,
                "normalize": self.normalize if self.normalize is not None else False,
                "policy": self.policy, "policy_kwargs": copy.deepcopy(self.policy_kwargs),
                **copy.deepcopy(self.algo_kwargs), "env_kwargs": copy.deepcopy(self.env_kwargs),
                "reward": copy.deepcopy(self.reward), "eval": {"freq": self.eval_freq, "episodes": self.eval_episodes}}

    def sb3_policy_kwargs(self) -> Dict[str, Any]:
        """``policy_kwargs`` with ``activation_fn`` resolved to the torch module class."""
        kwargs = dict(self.policy_kwargs)
        if "activation_fn" in kwargs:
            # torch is optional (the train extra); the CLI imports this module without it.
            import torch.nn as nn

            classes = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
            kwargs["activation_fn"] = classes[kwargs["activation_fn"]]
        return kwargs


def hyperparams_path(algo: str) -> Path:
    """The shipped file of `algo` (``configs/hyperparams/<algo>.yaml``)."""
    for directory in scenario_directories():
        path = directory / "hyperparams" / f"{algo}.yaml"
        if path.is_file():
            return path
    raise ConfigError(f"no hyperparameter file for algo {algo!r} (looked for hyperparams/{algo}.yaml)")


def load_hyperparams(algo: str, env_kind: str, path: Union[str, Path, None] = None) -> Hyperparams:
    """Read `env_kind`'s entry for `algo` from `path` (default: the shipped file).

    Raises:
        ConfigError: unknown learner, missing entry, unknown or invalid key.
    """
    algorithm_class(algo)  # an unknown algo is refused before any file is read
    if env_kind not in ENV_KINDS:
        raise ConfigError(f"unknown learner {env_kind!r}; expected one of {list(ENV_KINDS)}")
    path = Path(path) if path is not None else hyperparams_path(algo)
    tree = read_yaml(path)
    if env_kind not in tree:
        raise ConfigError(f"{path} has no entry {env_kind!r} (entries: {sorted(k for k in tree if k != 'default')})")
    try:
        return entry_from_dict(algo, env_kind, tree[env_kind], source=str(path))
    except ConfigError as error:
        raise ConfigError(f"{path}: {env_kind}: {error}") from None


def entry_from_dict(algo: str, env_kind: str, entry: Any, source: str = "") -> Hyperparams:
    """Validate one entry (a mapping) into :class:`Hyperparams`."""
    if not isinstance(entry, dict):
        raise ConfigError(f"the entry must be a mapping, got {type(entry).__name__}")
    entry = copy.deepcopy(entry)
    accepted = set(inspect.signature(algorithm_class(algo).__init__).parameters) - {"self", "policy", "env"}
    algo_kwargs = {key: value for key, value in entry.items() if key not in ENTRY_KEYS}
    for key in algo_kwargs:
        if key not in accepted:
            hint = difflib.get_close_matches(key, sorted(accepted | set(ENTRY_KEYS)), n=1)
            raise ConfigError(f"unknown key {key!r}" + (f"; did you mean {hint[0]!r}?" if hint else ""))
    for key in ("seed", "tensorboard_log", "verbose", "device"):
        if key in algo_kwargs:
            raise ConfigError(f"{key!r} is set by `cable-comanip train`, not by the hyperparameter file")
    normalize = entry.get("normalize", False)
    if normalize is True:
        normalize = {}
    if normalize is not False and not isinstance(normalize, dict):
        raise ConfigError(f"normalize must be true, false or a mapping of VecNormalize arguments, got {normalize!r}")
    policy_kwargs = entry.get("policy_kwargs") or {}
    if not isinstance(policy_kwargs, dict):
        raise ConfigError("policy_kwargs must be a mapping")
    activation = policy_kwargs.get("activation_fn")
    if activation is not None and activation not in _ACTIVATIONS:
        raise ConfigError(f"policy_kwargs.activation_fn={activation!r}; expected one of {list(_ACTIVATIONS)}")
    reward = entry.get("reward") or {}
    if not isinstance(reward, dict):
        raise ConfigError("reward must be a mapping of wrapper name -> arguments")
    for key, value in reward.items():
        if key not in REWARD_KEYS:
            hint = difflib.get_close_matches(str(key), REWARD_KEYS, n=1)
            raise ConfigError(f"unknown reward wrapper {key!r}" + (f"; did you mean {hint[0]!r}?" if hint else "")
                              + f" (known: {list(REWARD_KEYS)})")
        if not isinstance(value, dict):
            raise ConfigError(f"reward.{key} must be a mapping of arguments")
    if "gamma" in reward.get("potential_shaping", {}):
        raise ConfigError("reward.potential_shaping.gamma is the algorithm's gamma; set gamma instead")
    evaluation = entry.get("eval") or {}
    unknown = set(evaluation) - set(EVAL_KEYS)
    if unknown:
        raise ConfigError(f"unknown eval key(s) {sorted(unknown)}; expected {list(EVAL_KEYS)}")
    env_kwargs = entry.get("env_kwargs") or {}
    if not isinstance(env_kwargs, dict):
        raise ConfigError("env_kwargs must be a mapping of config overrides")
    hyperparams = Hyperparams(
        algo=algo, env_kind=env_kind,
        n_envs=_positive_int("n_envs", entry.get("n_envs", 1)),
        n_timesteps=_positive_int("n_timesteps", entry.get("n_timesteps", 1_000_000)),
        normalize=None if normalize is False else normalize,
        policy=str(entry.get("policy", "MlpPolicy")), policy_kwargs=policy_kwargs, algo_kwargs=algo_kwargs,
        env_kwargs=env_kwargs, reward=reward,
        eval_freq=_non_negative_int("eval.freq", evaluation.get("freq", 0)),
        eval_episodes=_positive_int("eval.episodes", evaluation.get("episodes", 5)),
        source=source)
    gamma = hyperparams.gamma
    if not 0.0 < gamma <= 1.0:
        raise ConfigError(f"gamma={gamma} must be in (0, 1]")
    return hyperparams


def _positive_int(name: str, value: Any) -> int:
    number = _non_negative_int(name, value)
    if number < 1:
        raise ConfigError(f"{name}={value!r} must be >= 1")
    return number


def _non_negative_int(name: str, value: Any) -> int:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} is not a number") from None
    if number != int(number) or number < 0:
        raise ConfigError(f"{name}={value!r} must be a whole number >= 0")
    return int(number)

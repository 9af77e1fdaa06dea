"""Trained models as policies of the parallel env, for evaluation and the comparison.

A :class:`LearnedPolicy` turns an SB3 model of any learner into the evaluation contract
``observations dict -> actions dict`` on the parallel env (see :mod:`cable_comanip_env.tools.evaluate`):

* ``slave-only`` / ``master-only``: the model acts for its robot from that robot's own
  observation; the other robot runs the admittance baseline, as in training;
* ``shared``: the one model acts for both robots, each from its own padded, id-tagged
  observation (:func:`~cable_comanip_env.learning.shared.shared_observation`);
* ``centralized``: the model acts for both from the env's full ``state()`` (the oracle).

Actions are the model's deterministic ones (the mean of a Gaussian policy). Observations are
normalised with the run's saved ``VecNormalize`` statistics, frozen.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np
import yaml

from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.hyperparams import ENV_KINDS
from cable_comanip_env.learning.shared import shared_observation


class LearnedPolicy:
    """An SB3 model as a parallel-env policy.

    Args:
        model: the SB3 model (anything with ``predict(obs, deterministic=True)``).
        env_kind: the learner it was trained as (:data:`~.hyperparams.ENV_KINDS`).
        normalizer: the run's ``VecNormalize`` (or None); only its observation statistics are used.
    """

    def __init__(self, model, env_kind: str, normalizer=None):
        if env_kind not in ENV_KINDS:
            raise ConfigError(f"unknown learner {env_kind!r}; expected one of {list(ENV_KINDS)}")
        self.model = model
        self.env_kind = env_kind
        self.normalizer = normalizer

    def for_env(self, env):
        """``observations -> actions`` for one episode of the parallel env `env`.

        Raises:
            ValueError: the env's spaces do not match what the model was trained on.
        """
        core = env.unwrapped
        expected = self.model.observation_space.shape
        if self.env_kind == "centralized":
            self._check(expected, core.state_space.shape)
            return lambda observations: self._centralized(core)
        if self.env_kind == "shared":
            size = max(core.observation_space(a).shape[0] for a in AGENTS)
            self._check(expected, (size + len(AGENTS),))
            return lambda observations: self._shared(observations, size)
        from baselines import AdmittancePolicy

        learner = self.env_kind.split("-")[0]
        self._check(expected, core.observation_space(learner).shape)
        partner = AdmittancePolicy(core)
        return lambda observations: {**partner.act({a: o for a, o in observations.items() if a != learner}),
                                     learner: self._predict(observations[learner][None])[0]}

    # ------------------------------------------------------------------ internals
    def _predict(self, batch: np.ndarray) -> np.ndarray:
        if self.normalizer is not None:
            batch = self.normalizer.normalize_obs(batch)
        actions, _ = self.model.predict(batch.astype(np.float32), deterministic=True)
        return np.asarray(actions, dtype=np.float32)

    def _shared(self, observations: Mapping[str, np.ndarray], size: int) -> Dict[str, np.ndarray]:
        batch = np.stack([shared_observation(observations[a], a, size) for a in AGENTS])
        actions = self._predict(batch)
        return {agent: actions[i] for i, agent in enumerate(AGENTS)}

    def _centralized(self, core) -> Dict[str, np.ndarray]:
        space = core.state_space
        action = self._predict(np.clip(core.state(), space.low, space.high)[None])[0]
        return {agent: action[3 * i:3 * i + 3] for i, agent in enumerate(AGENTS)}

    def _check(self, expected, actual) -> None:
        if tuple(expected) != tuple(actual):
            raise ValueError(f"the {self.env_kind} model takes observations of shape {tuple(expected)}, "
                             f"but this env gives {tuple(actual)} (trained on another observation layout?)")


@dataclass
class TrainedRun:
    """A run directory written by :func:`~cable_comanip_env.learning.train.train`, loaded.

    Attributes:
        path: the directory.
        env_kind: the learner (``slave-only``, ...).
        algo: ``ppo`` or ``sac``.
        settings: the run's ``train.yaml`` (seed, budget, scenario, overrides, hyperparameters).
        policy: the model as a :class:`LearnedPolicy`.
    """

    path: Path
    env_kind: str
    algo: str
    settings: Dict[str, Any]
    policy: LearnedPolicy

    @property
    def label(self) -> str:
        """``<algo> <learner>`` plus the directory name, for tables."""
        return f"{self.algo} {self.env_kind} ({self.path.name})"

    def policy_factory(self, env):
        """:data:`~cable_comanip_env.tools.evaluate.PolicyFactory` of this run."""
        return self.policy.for_env(env)


def load_run(path: Union[str, Path]) -> TrainedRun:
    """Load a run directory (``model.zip``, ``train.yaml``, optional ``vecnormalize.pkl``).

    Raises:
        FileNotFoundError: the directory lacks ``model.zip`` or ``train.yaml``.
        ConfigError: ``train.yaml`` names an unknown learner or algorithm.
    """
    path = Path(path)
    for name in ("model.zip", "train.yaml"):
        if not (path / name).is_file():
            # best/ holds only the model files; its settings are those of the run above it.
            if name == "train.yaml" and (path.parent / name).is_file():
                continue
            raise FileNotFoundError(f"{path} is not a training run directory: {name} is missing")
    settings_file = path / "train.yaml" if (path / "train.yaml").is_file() else path.parent / "train.yaml"
    settings = yaml.safe_load(settings_file.read_text()) or {}
    env_kind, algo = settings.get("env"), settings.get("algo")
    if env_kind not in ENV_KINDS:
        raise ConfigError(f"{settings_file}: unknown learner {env_kind!r}")
    model = algorithm_class(str(algo)).load(path / "model.zip", device="cpu")
    normalizer = load_normalizer(path / "vecnormalize.pkl")
    return TrainedRun(path, env_kind, str(algo), settings, LearnedPolicy(model, env_kind, normalizer))


def load_normalizer(path: Path) -> Optional[Any]:
    """A saved ``VecNormalize`` without its vector env (only ``normalize_obs`` is used), or None."""
    if not path.is_file():
        return None
    with open(path, "rb") as handle:
        normalizer = pickle.load(handle)
    normalizer.training = False
    return normalizer

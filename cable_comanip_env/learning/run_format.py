"""The data-only files of a run directory: policy weights as tensors, normalisation as JSON.

A run directory written by :func:`~cable_comanip_env.learning.train.train` holds no pickle, so
loading a run someone shared cannot run code:

=======================  ===================================================================
``policy.pt``            the SB3 policy's ``state_dict()`` (tensors only), ``torch.save``-d and
                         read back with ``torch.load(..., weights_only=True)``
``normalization.json``   the ``VecNormalize`` statistics (:mod:`.normalization`), if the
                         learner normalised its observations
=======================  ===================================================================

The architecture is not stored as code either: :func:`build_policy` rebuilds it from the run's
``train.yaml`` (policy name and ``policy_kwargs``) and the learner's spaces, which the env kind
and the run's ``config.yaml`` determine (:func:`~.learner_envs.learner_spaces`; a ``mappo`` run's
policy class and its actor's input size too, :func:`~.learner_envs.learner_policy`); the weights
must then fit it exactly. Old run directories (``model.zip``, ``vecnormalize.pkl``: SB3's
cloudpickled model and the pickled ``VecNormalize``) are recognised by :func:`run_format`.
"""

from __future__ import annotations

import json
import math
import pickle
import shutil
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy

from cable_comanip_env.core.config import load_config
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.core.validation import quote
from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.hyperparams import Hyperparams
from cable_comanip_env.learning.normalization import NormalizationStats

#: Version of the run directory layout, recorded in ``metadata.json`` as ``run_format``.
RUN_FORMAT = 1
POLICY_FILE = "policy.pt"
NORMALIZATION_FILE = "normalization.json"
#: Files of old run directories: loading them unpickles, which can run arbitrary code.
PICKLE_FILES = ("model.zip", "vecnormalize.pkl")
#: The subdirectory of a run trained next to a learned partner (``train --partner``): that partner's run.
PARTNER_DIR = "partner"
#: The files of a run directory that describe it (a ``best/`` checkpoint holds only the weights).
RUN_FILES = ("config.yaml", "train.yaml", "metadata.json")


def run_format(directory: Union[str, Path]) -> Optional[str]:
    """``"data"`` (has ``policy.pt``), ``"pickle"`` (only the old pickled files) or None (neither)."""
    directory = Path(directory)
    if (directory / POLICY_FILE).is_file():
        return "data"
    if any((directory / name).is_file() for name in PICKLE_FILES):
        return "pickle"
    return None


def checkpoint_name(source: Union[str, Path]) -> str:
    """``best`` for a run's validation-best ``best/`` directory (weights only), else ``final``."""
    source = Path(source)
    return "best" if source.name == "best" and not (source / "train.yaml").is_file() else "final"


def selection_key(record: Dict[str, Any], position_tolerance: float, attitude_tolerance: float) -> Tuple[float, float]:
    """How ``best/`` is chosen among a run's validations (larger is better): the success rate,
    then minus the sum of the median final errors in units of the success tolerances (m, rad);
    a missing or non-finite error counts as infinitely large."""
    def error(name: str) -> float:
        value = record.get(name)
        return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else math.inf

    errors = (error("median_final_position_error") / position_tolerance
              + error("median_final_attitude_error") / attitude_tolerance)
    return float(record["success_rate"]), -errors


def best_validation(evaluations: List[Dict[str, Any]], position_tolerance: float,
                    attitude_tolerance: float) -> Optional[Dict[str, Any]]:
    """The validation record whose policy ``best/`` holds: the first strict improvement of
    :func:`selection_key`, as training kept it; None for an empty history."""
    best, best_key = None, None
    for record in evaluations:
        key = selection_key(record, position_tolerance, attitude_tolerance)
        if best_key is None or key > best_key:
            best, best_key = record, key
    return best


def _checkpoint_record(run_dir: Path, checkpoint: str, metadata: Dict[str, Any]) -> Dict[str, Any]:
    """``metadata.json``'s ``checkpoint`` block of a copied run: which policy of `run_dir` it holds."""
    record: Dict[str, Any] = {"name": checkpoint, "copied_from": str(run_dir)}
    evaluations = metadata.get("evaluations")
    if checkpoint == "best" and isinstance(evaluations, list) and evaluations:
        task = load_config(run_dir / "config.yaml").task  # the tolerances the run was validated with
        chosen = best_validation(evaluations, task.success_position_tolerance, task.success_attitude_tolerance)
        if chosen is not None:
            record["timesteps"] = int(chosen["timesteps"])
    elif checkpoint == "final" and isinstance(metadata.get("timesteps"), int):
        record["timesteps"] = metadata["timesteps"]
    return record


def copy_run(source: Union[str, Path], target: Union[str, Path]) -> None:
    """Copy the data-only run `source` (a run directory, or its ``best/``) into the new directory
    `target` as a complete run: the weights of `source`, the description files of its run, and the
    run's trained partner (``partner/``) if it has one.

    The copy's ``metadata.json`` gains a ``checkpoint`` block saying which policy it holds:
    ``name`` (``final`` or ``best``), ``copied_from`` (the run directory) and ``timesteps`` (when the
    policy was saved; for ``best/``, the validation :func:`best_validation` picks). A copy of a
    copy keeps the first block.

    Raises:
        FileExistsError: `target` exists. FileNotFoundError: a file the run needs is missing.
    """
    source, target = Path(source), Path(target)
    checkpoint = checkpoint_name(source)
    run_dir = source.parent if checkpoint == "best" else source
    if not (source / POLICY_FILE).is_file():
        raise FileNotFoundError(f"{source} is not a data-only run directory: {POLICY_FILE} is missing")
    missing = [name for name in RUN_FILES if not (run_dir / name).is_file()]
    if missing:
        raise FileNotFoundError(f"{run_dir} is not a complete run directory: {', '.join(missing)} missing")
    metadata = json.loads((run_dir / "metadata.json").read_text())
    if not isinstance(metadata, dict):
        raise ValueError(f"{run_dir / 'metadata.json'}: expected a JSON object")
    if "checkpoint" not in metadata:
        metadata["checkpoint"] = _checkpoint_record(run_dir, checkpoint, metadata)
    target.mkdir(parents=True)
    for name in (POLICY_FILE, NORMALIZATION_FILE):
        if (source / name).is_file():
            shutil.copy2(source / name, target / name)
    for name in RUN_FILES:
        if name != "metadata.json":
            shutil.copy2(run_dir / name, target / name)
    (target / "metadata.json").write_text(json.dumps(metadata, indent=2) + "\n")
    if (run_dir / PARTNER_DIR).is_dir():
        shutil.copytree(run_dir / PARTNER_DIR, target / PARTNER_DIR)


def save_policy(directory: Union[str, Path], policy: BasePolicy, normalizer: Any = None) -> None:
    """Write ``policy.pt`` and, given the run's ``VecNormalize`` (or its :class:`NormalizationStats`),
    ``normalization.json`` into `directory` (created).

    Args:
        directory: the run directory (or its ``best/``).
        policy: the SB3 policy (``model.policy``).
        normalizer: ``model.get_vec_normalize_env()``, a :class:`NormalizationStats`, or None.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    state = {name: tensor.detach().cpu().clone() for name, tensor in policy.state_dict().items()}
    torch.save(state, directory / POLICY_FILE)
    if normalizer is not None:
        stats = normalizer if isinstance(normalizer, NormalizationStats) else NormalizationStats.from_vec_normalize(
            normalizer)
        stats.save(directory / NORMALIZATION_FILE)


def load_state_dict(path: Union[str, Path]) -> Dict[str, torch.Tensor]:
    """Read ``policy.pt`` with ``torch.load(weights_only=True)``: tensors and plain containers only,
    any other pickled object is refused before it is built.

    Raises:
        ValueError: not a weights file, something other than named tensors, non-finite weights.
    """
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, TypeError, AttributeError) as error:
        raise ValueError(f"{path}: not a data-only weights file (torch.load with weights_only=True refused it: "
                         f"{_torch_reason(error)}); nothing in it was run") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise ValueError(f"{path}: expected a mapping of parameter names to tensors, got {type(state).__name__}")
    for name, tensor in state.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{path}: parameter {quote(name, 60)} has non-finite values")
    return state


def _torch_reason(error: BaseException) -> str:
    """The informative part of torch.load's refusal, short (its message also advises weights_only=False)."""
    text = " ".join(str(error).split())
    marker = "WeightsUnpickler error:"
    if marker in text:
        detail = text.split(marker, 1)[1].split(". ", 1)[0].split(" Check the documentation", 1)[0].strip()
        return f"{detail or 'unsupported content'}"[:160]
    return (text or type(error).__name__)[:160]


def build_policy(hyperparams: Hyperparams, observation_space: spaces.Space, action_space: spaces.Space,
                 policy_spec: Optional[Tuple[Any, Dict[str, Any]]] = None) -> BasePolicy:
    """A freshly initialised SB3 policy of the entry's architecture, as the algorithm builds it.

    The initialisation draws from torch's global generator inside a forked generator state, so
    loading a run does not change the caller's random numbers.

    Args:
        hyperparams: the run's entry.
        observation_space, action_space: the learner's spaces.
        policy_spec: ``(policy class, policy_kwargs)`` where the learner builds its own policy class
            (:func:`~.learner_envs.learner_policy`: ``mappo``'s centralized-critic policy); None: the
            entry's policy name and ``policy_kwargs``.

    Raises:
        ConfigError: the entry names a policy the algorithm does not have.
    """
    algorithm = algorithm_class(hyperparams.algo)
    aliases: Dict[str, Any] = getattr(algorithm, "policy_aliases", {})
    if hyperparams.policy not in aliases:
        raise ConfigError(f"policy {quote(hyperparams.policy, 60)} is not a {hyperparams.algo} policy "
                          f"(expected one of {sorted(aliases)})")
    policy_class, policy_kwargs = policy_spec or (aliases[hyperparams.policy], hyperparams.sb3_policy_kwargs())
    # The algorithms pass use_sde to the policy constructor themselves (PPO directly, SAC via policy_kwargs).
    use_sde = bool(hyperparams.algo_kwargs.get("use_sde", False))
    kwargs = {**policy_kwargs, "optimizer_class": ActingOnlyOptimizer}
    with torch.random.fork_rng(devices=[]):
        policy = policy_class(observation_space, action_space, _no_learning, use_sde=use_sde, **kwargs)
    policy.set_training_mode(False)
    return policy


def load_policy(directory: Union[str, Path], hyperparams: Hyperparams, observation_space: spaces.Box,
                action_space: spaces.Box, policy_spec: Optional[Tuple[Any, Dict[str, Any]]] = None,
                ) -> Tuple[BasePolicy, Optional[NormalizationStats]]:
    """The policy and normalisation statistics of a data-only run directory (or its ``best/``).

    Args:
        directory: holds ``policy.pt`` (and ``normalization.json`` if the entry normalises).
        hyperparams: the run's entry (from ``train.yaml``): the architecture.
        observation_space, action_space: the learner's spaces (from the run's config).
        policy_spec: as :func:`build_policy`'s.

    Raises:
        FileNotFoundError: ``normalization.json`` missing although the entry normalises.
        ValueError: the weights or statistics are invalid or do not fit the architecture.
    """
    directory = Path(directory)
    state = load_state_dict(directory / POLICY_FILE)
    policy = build_policy(hyperparams, observation_space, action_space, policy_spec)
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as error:
        detail = " ".join(str(error).split())[:300]
        raise ValueError(f"{directory / POLICY_FILE}: the weights do not fit the architecture of the run's "
                         f"train.yaml and config.yaml ({detail})") from None
    stats_file = directory / NORMALIZATION_FILE
    stats = None
    if hyperparams.normalize is not None:
        if not stats_file.is_file():
            raise FileNotFoundError(f"{stats_file} is missing (the run normalises its observations)")
        stats = NormalizationStats.load(stats_file)
        shape = tuple(observation_space.shape or ())
        if hyperparams.frame_stack > 1:  # the statistics are those of one observation of the stack
            shape = shape[:-1] + (shape[-1] // hyperparams.frame_stack,)
        if stats.obs_mean.shape != shape:
            raise ValueError(f"{stats_file}: statistics of {stats.obs_mean.size} observation entries, but the "
                             f"policy observes {tuple(shape)}")
    elif stats_file.is_file():
        raise ValueError(f"{stats_file} exists but the run's hyperparameters say normalize: false")
    return policy, stats


class ActingOnlyOptimizer:
    """The optimizer of a loaded policy, which only acts.

    SB3's policies build their optimizer in the constructor, and building any torch optimizer
    imports ``torch._dynamo`` (about 1.5 s of CPU), which loading a run for evaluation does not
    need. Stepping it is an error: train from the algorithm, not from a loaded policy.
    """

    def __init__(self, params: Any, lr: float = 0.0, **kwargs: Any) -> None:
        self.param_groups: List[Dict[str, Any]] = []

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Nothing to clear."""

    def step(self, closure: Any = None) -> None:
        raise RuntimeError("this policy was loaded to act (load_run); it has no optimizer to step")


def _no_learning(_progress_remaining: float) -> float:
    """The learning-rate schedule of a policy that only acts (its optimizer is never stepped)."""
    return 0.0


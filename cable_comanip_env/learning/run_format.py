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

Every file of a run is opened through :func:`run_file`, which refuses a symlink that leaves the
run directory (``policy.pt -> /etc/passwd``, ``partner -> .``) and anything that is not a regular
file (a FIFO would block the reader); the network is bounded (:func:`check_policy_size`) before
it is built.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy

from cable_comanip_env.core.config import load_config, read_json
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
#: Largest ``policy.pt`` read [bytes] (a shipped one is about 50 kB; the parameter bound is 40 MB).
MAX_POLICY_BYTES = 256 << 20
#: Most parameters (weights and biases, actor and critic together) a run's network may have,
#: checked from ``net_arch`` and the learner's spaces before the network is built (10 million
#: float32 are 40 MB; the shipped networks have about 10,000).
MAX_POLICY_PARAMETERS = 10_000_000
#: The first bytes of a file ``torch.save`` writes (a zip archive).
_ZIP_MAGIC = b"PK\x03\x04"


def run_file(root: Union[str, Path], name: str, *, directory: bool = False) -> Optional[Path]:
    """``root / name`` checked before anything reads it; None when nothing is there.

    Args:
        root: the run (or team) directory the file belongs to.
        name: the file (or folder) inside it, e.g. ``policy.pt``, ``partner``.
        directory: expect a folder (``partner``, a team member) rather than a regular file.

    Raises:
        ConfigError: a symlink that leaves `root` or points at `root` itself (a loop), a dangling
            or looping symlink, or something that is not a regular file (a folder, a FIFO, a
            device) where a file is expected, or not a folder where one is expected.
    """
    root = Path(root)
    path = root / name
    if not os.path.lexists(path):
        return None
    try:
        resolved = path.resolve(strict=True)
        top = root.resolve(strict=True)
    except (OSError, RuntimeError) as error:  # a dangling symlink, a loop of symlinks
        reason = error.strerror if isinstance(error, OSError) and error.strerror else "a symlink loop"
        raise ConfigError(f"{path}: cannot be resolved ({reason})") from None
    if resolved == top:
        raise ConfigError(f"{path} leaves the run directory {root}: it is a symlink to the directory itself (a loop)")
    if top not in resolved.parents:
        raise ConfigError(f"{path} leaves the run directory {root}: it is a symlink to {quote(str(resolved), 80)}")
    mode = resolved.stat().st_mode
    if directory and not stat.S_ISDIR(mode):
        raise ConfigError(f"{path} is not a directory")
    if not directory and not stat.S_ISREG(mode):
        raise ConfigError(f"{path} is not a regular file")
    return path


def run_format(directory: Union[str, Path]) -> Optional[str]:
    """``"data"`` (has ``policy.pt``), ``"pickle"`` (only the old pickled files) or None (neither)."""
    directory = Path(directory)
    if os.path.lexists(directory / POLICY_FILE):  # whatever it is: reading it checks it (run_file)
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
        ConfigError: a file that :func:`run_file` refuses, or a ``metadata.json`` that
            :func:`read_metadata` refuses (nothing is written).
    """
    source, target = Path(source), Path(target)
    checkpoint = checkpoint_name(source)
    run_dir = source.parent if checkpoint == "best" else source
    if run_file(source, POLICY_FILE) is None:
        raise FileNotFoundError(f"{source} is not a data-only run directory: {POLICY_FILE} is missing")
    missing = [name for name in RUN_FILES if run_file(run_dir, name) is None]
    if missing:
        raise FileNotFoundError(f"{run_dir} is not a complete run directory: {', '.join(missing)} missing")
    run_file(source, NORMALIZATION_FILE)
    partner = run_file(run_dir, PARTNER_DIR, directory=True)
    metadata = read_metadata(run_dir / "metadata.json")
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
    if partner is not None:
        shutil.copytree(partner, target / PARTNER_DIR)


def read_metadata(path: Union[str, Path]) -> Dict[str, Any]:
    """A run's ``metadata.json`` (:func:`~cable_comanip_env.core.config.read_json`: bounded in size
    and nesting, no duplicate keys).

    Raises:
        ConfigError: not a JSON object, or refused by ``read_json``; naming the file.
    """
    metadata = read_json(path)
    if not isinstance(metadata, dict):
        raise ConfigError(f"{path}: expected a JSON object, got {type(metadata).__name__}")
    return metadata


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

    A file larger than :data:`MAX_POLICY_BYTES`, or one that is not the zip archive ``torch.save``
    writes (a text file, say), is refused before torch reads it; whatever else torch's reader
    raises on a damaged file becomes the same one-line ``ValueError``.

    Raises:
        ValueError: not a weights file, something other than named tensors, non-finite weights.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as file:
            head = file.read(len(_ZIP_MAGIC))
    except OSError as error:
        raise ValueError(f"{path}: cannot be read ({error.strerror or error})") from None
    if size > MAX_POLICY_BYTES:
        raise ValueError(f"{path}: {size:,} bytes; a weights file is at most {MAX_POLICY_BYTES:,}")
    if head != _ZIP_MAGIC:
        raise ValueError(f"{path}: not a torch weights file (torch.save writes a zip archive; this file starts "
                         f"with {head!r}); nothing in it was run")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # the weights-only unpickler's refusals, and a damaged archive's any error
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
        ConfigError: the entry names a policy the algorithm does not have, or a network larger
            than :data:`MAX_POLICY_PARAMETERS` (checked before anything is allocated).
    """
    check_policy_size(hyperparams, observation_space, action_space)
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


def policy_parameters(hyperparams: Hyperparams, observation_space: spaces.Space, action_space: spaces.Space) -> int:
    """How many parameters (weights and biases) the entry's network has on these spaces, counted
    from ``net_arch`` without building it: PPO the actor MLP with its action head and log-std,
    and the value MLP with its head; SAC the actor MLP with its mean and log-std heads, and
    ``n_critics`` Q-networks on observation and action, twice (the target networks). An upper
    bound for ``mappo``, whose actor reads only part of the observation.
    """
    observations = int(math.prod(observation_space.shape or (1,)))
    actions = int(math.prod(action_space.shape or (1,)))
    sac = hyperparams.algo == "sac"
    arch = hyperparams.policy_kwargs.get("net_arch", [256, 256] if sac else {"pi": [64, 64], "vf": [64, 64]})
    actor = arch.get("pi", []) if isinstance(arch, dict) else arch
    critic = arch.get("qf" if sac else "vf", []) if isinstance(arch, dict) else arch

    def mlp(inputs: int, layers: List[int], outputs: int) -> int:
        sizes = [inputs, *layers, outputs]
        return sum(a * b + b for a, b in zip(sizes, sizes[1:]))

    last = actor[-1] if actor else observations
    if sac:
        n_critics = int(hyperparams.policy_kwargs.get("n_critics", 2))
        return mlp(observations, actor, actions) + last * actions + actions + \
            2 * n_critics * mlp(observations + actions, critic, 1)
    log_std = last * actions if hyperparams.algo_kwargs.get("use_sde") else actions
    return mlp(observations, actor, actions) + log_std + mlp(observations, critic, 1)


def check_policy_size(hyperparams: Hyperparams, observation_space: spaces.Space, action_space: spaces.Space) -> None:
    """Refuse a network of more than :data:`MAX_POLICY_PARAMETERS` parameters
    (:func:`policy_parameters`), before any of it is allocated.

    Raises:
        ConfigError: naming ``net_arch`` and the count.
    """
    count = policy_parameters(hyperparams, observation_space, action_space)
    if count > MAX_POLICY_PARAMETERS:
        arch = hyperparams.policy_kwargs.get("net_arch")
        raise ConfigError(f"policy_kwargs.net_arch {quote(arch, 60)} makes a network of {count:,} parameters "
                          f"(at most {MAX_POLICY_PARAMETERS:,})")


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
    policy_file = run_file(directory, POLICY_FILE)
    if policy_file is None:
        raise FileNotFoundError(f"{directory} is not a training run directory: {POLICY_FILE} is missing")
    stats_file = run_file(directory, NORMALIZATION_FILE)  # checked before anything is read
    state = load_state_dict(policy_file)
    policy = build_policy(hyperparams, observation_space, action_space, policy_spec)
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as error:
        detail = " ".join(str(error).split())[:300]
        raise ValueError(f"{directory / POLICY_FILE}: the weights do not fit the architecture of the run's "
                         f"train.yaml and config.yaml ({detail})") from None
    stats = None
    if hyperparams.normalize is not None:
        if stats_file is None:
            raise FileNotFoundError(f"{directory / NORMALIZATION_FILE} is missing (the run normalises its "
                                    "observations)")
        stats = NormalizationStats.load(stats_file)
        shape = tuple(observation_space.shape or ())
        if hyperparams.frame_stack > 1:  # the statistics are those of one observation of the stack
            shape = shape[:-1] + (shape[-1] // hyperparams.frame_stack,)
        if stats.obs_mean.shape != shape:
            raise ValueError(f"{stats_file}: statistics of {stats.obs_mean.size} observation entries, but the "
                             f"policy observes {tuple(shape)}")
    elif stats_file is not None:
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


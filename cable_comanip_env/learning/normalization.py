"""The observation normalisation of a trained run as plain data (JSON), not a pickled ``VecNormalize``.

SB3's ``VecNormalize`` keeps running statistics of the observations (and of the discounted
returns) and normalises each observation as ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs,
clip_obs)``. Its own ``save`` pickles the whole object, and unpickling a file can run any code,
so a run directory stores the statistics as JSON instead (``normalization.json``) and
:class:`NormalizationStats` applies them.

**The standard-deviation floor.** An entry that is constant in training (the pre-mission
commands of a learner trained on one scenario, the centralized state's target, t_L and the
roll rate about the beam's axis) has a running variance of ~1e-9: SB3's formula divides it by
``sqrt(var + epsilon)`` ~ 1e-4, so a command change of 1-2 mm or 1-2 mN at evaluation pins that
input at +-clip_obs. Every normalisation of this project (training's
:class:`~cable_comanip_env.learning.learner_envs.FlooredVecNormalize` and
:meth:`NormalizationStats.normalize_obs`) runs :func:`normalize_observations`, which divides by
``max(sqrt(var + epsilon), floor)`` with the per-entry floor of :func:`std_floor`::

    floor_i = max(std_floor_relative * |mean_i|, std_floor_absolute)

in the entry's own unit (m, m/s, N, rad/s, -): by default 4 % of the entry's magnitude
(:data:`STD_FLOOR_RELATIVE`) and at least 0.01 (:data:`STD_FLOOR_ABSOLUTE`). A change of a
constant command by 20 % of its value is then ~5 normalised units instead of ~10^3. The default is
below the training spread of every entry that varies in the shipped runs (the smallest ratio of
spread to magnitude there is 0.051, the smallest spread 0.021), so on those entries the
normalisation is SB3's to the bit, and the shipped runs act as before at the nominal scenario.

**The force-error input (optional, off by default).** A robot's own cable force ``f_i`` and its
own command ``f̄_i`` are both in its observation (columns :data:`FORCE_COLUMNS` and
:data:`COMMAND_COLUMNS` of every agent's layout). A learned slave must hold ``f_i`` on ``f̄_i`` to a
few mN, but the running statistics divide the force inputs by their training spread (3-5 N), so
that error is ~0.01 of a normalised unit (docs/learning.md measures it). With
``force_error_scale = s`` > 0 [N] the three normalised force inputs are replaced by::

    clip(asinh((f_i - f̄_i) / s), -clip_obs, clip_obs)

(linear, slope 1/s, within ~s of the command; logarithmic beyond). Nothing is lost: f̄_i is still an
input and asinh is invertible. Every other entry is normalised as above. The centralized learner,
whose input is the state, cannot take it.

**Hidden inputs (optional, off by default).** ``hidden_inputs`` names blocks of an agent's
observation (any of :data:`HIDEABLE_BLOCKS`) whose normalised entries are set to 0, the training
mean, at every step: the policy does not see them. The force-error input still takes the raw
command f̄_i, so a slave with ``hidden_inputs: [forcing_input, expected_cable_force]`` sees its
own position, velocity and ``asinh((f_i - f̄_i) / s)`` only, and a change of its commands (another
t_L, controller mass or anchors) reaches it only through that error. (A policy trained on a
constant command learns nothing from it, and the shipped slaves, whose command inputs move far
outside their training range at another t_L, crash there; hiding a slave's commands did not make
it robust either: docs/learning.md measures both.) ``cable_force`` cannot be hidden while it
carries the force-error input.

The file (every array a list of floats, written with full float64 precision)::

    {"format": 4,
     "norm_obs": true, "norm_reward": true, "clip_obs": 10.0, "clip_reward": 10.0,
     "epsilon": 1e-08, "gamma": 0.995, "std_floor_relative": 0.04, "std_floor_absolute": 0.01,
     "force_error": null, "hidden": null,
     "obs_rms": {"mean": [...], "var": [...], "count": 6000648.0001},
     "ret_rms": {"mean": 0.0, "var": 1.0, "count": 1.0}}

with ``"force_error": {"scale": 0.2, "measured": [6, 7, 8], "command": [12, 13, 14]}`` when the
force-error input is on, and ``"hidden": {"blocks": ["forcing_input", "expected_cable_force"],
"columns": [9, 10, 11, 12, 13, 14]}`` with hidden inputs (the columns written out, so the file says
what it does). A format-1 file (written before the floor existed, no ``std_floor_*`` keys) is read
with the default floor; format 1 and 2 files (no ``force_error`` key) without the force-error
input; format 1-3 files (no ``hidden`` key) with every input seen. Only ``obs_rms``, the floor,
the force-error input, the hidden inputs and the observation flags act on a loaded policy; the
return statistics are kept so the file holds everything ``VecNormalize`` had.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.core.config import read_json
from cable_comanip_env.core.validation import ConfigError, quote, strict_number
from cable_comanip_env.task.observations import COMMAND_BLOCKS, MEASURED_BLOCKS

#: Version of the ``normalization.json`` layout (2: with the standard-deviation floor; 3: with
#: the ``force_error`` key; 4: with the ``hidden`` key).
FORMAT = 4
#: The layouts this version reads (1: no floor keys, read with the default floor; 1 and 2: no
#: force-error input; 1-3: no hidden inputs).
READ_FORMATS = (1, 2, 3, 4)


def _block_columns(name: str) -> Tuple[int, ...]:
    """The columns of block `name` in every agent's observation: each layout starts with
    ``MEASURED_BLOCKS`` and the first two ``COMMAND_BLOCKS`` (see ``task.observations``), and a
    shared, received or stacked input keeps the agent's own observation first."""
    start = 3 * (MEASURED_BLOCKS + COMMAND_BLOCKS).index(name)
    return (start, start + 1, start + 2)


#: The own measured cable force f_i in an agent's observation [N] (``cable_force``).
FORCE_COLUMNS = _block_columns("cable_force")
#: The own command f̄_i in an agent's observation [N] (``expected_cable_force``).
COMMAND_COLUMNS = _block_columns("expected_cable_force")
#: The blocks of an agent's observation that ``hidden_inputs`` may name (each is at the same
#: columns in every agent's layout: :func:`_block_columns`).
HIDEABLE_BLOCKS = MEASURED_BLOCKS + COMMAND_BLOCKS[:2]
#: The default floor of an entry's standard deviation, relative to the magnitude of its mean [-].
STD_FLOOR_RELATIVE = 0.04
#: The default absolute floor of an entry's standard deviation, in the entry's own unit.
STD_FLOOR_ABSOLUTE = 0.01
_FLAGS = ("norm_obs", "norm_reward")
_NUMBERS = ("clip_obs", "clip_reward", "epsilon", "gamma")
_FLOORS = ("std_floor_relative", "std_floor_absolute")


def std_floor(mean: np.ndarray, relative: float = STD_FLOOR_RELATIVE,
              absolute: float = STD_FLOOR_ABSOLUTE) -> np.ndarray:
    """The per-entry floor of the standard deviation: ``max(relative * |mean|, absolute)``, in the
    entry's own unit (see the module docstring).

    Args:
        mean: the running mean of each observation entry (its own unit).
        relative: the floor relative to the entry's magnitude [-], >= 0.
        absolute: the smallest floor of any entry (the entry's unit), >= 0.
    """
    return np.maximum(relative * np.abs(mean), absolute)


def normalization_std(mean: np.ndarray, var: np.ndarray, epsilon: float, relative: float = STD_FLOOR_RELATIVE,
                      absolute: float = STD_FLOOR_ABSOLUTE) -> np.ndarray:
    """What each entry is divided by: ``max(sqrt(var + epsilon), std_floor(mean))`` (the entry's unit).

    Where the floor is below ``sqrt(var + epsilon)`` this is SB3's divisor exactly.
    """
    return np.maximum(np.sqrt(var + epsilon), std_floor(mean, relative, absolute))


def check_force_error_scale(value: Any, name: str = "normalize.force_error_scale") -> float:
    """The force-error input's scale s [N] as a float: 0 (off) or a finite number > 0.

    Raises:
        ConfigError: not a number, not finite, negative (named `name`).
    """
    scale = strict_number(name, value)
    if scale < 0:
        raise ConfigError(f"{name}={scale!r} must be >= 0 (0: off)")
    return scale


def check_hidden_inputs(value: Any, force_error_scale: float = 0.0,
                        name: str = "normalize.hidden_inputs") -> Tuple[str, ...]:
    """The hidden blocks as a tuple of names: a list of distinct names of :data:`HIDEABLE_BLOCKS`
    (empty: none), ``cable_force`` only without the force-error input.

    Raises:
        ConfigError: not a list of strings, an unknown or repeated block, or ``cable_force`` with
            ``force_error_scale > 0`` (named `name`).
    """
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)) or not all(isinstance(block, str) for block in value):
        raise ConfigError(f"{name} must be a list of observation blocks (of {list(HIDEABLE_BLOCKS)}), "
                          f"got {quote(value)}")
    unknown = [block for block in value if block not in HIDEABLE_BLOCKS]
    if unknown:
        raise ConfigError(f"{name}: unknown block {quote(unknown[0])}; expected some of {list(HIDEABLE_BLOCKS)}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{name} names a block twice: {quote(value)}")
    if "cable_force" in value and force_error_scale > 0:
        raise ConfigError(f"{name}: cable_force carries the force-error input (force_error_scale > 0); it cannot "
                          "be hidden")
    return tuple(value)


def hidden_columns(blocks: Sequence[str]) -> Tuple[int, ...]:
    """The observation columns of the hidden `blocks` (names of :data:`HIDEABLE_BLOCKS`), in order."""
    return tuple(column for block in blocks for column in _block_columns(block))


def normalize_observations(observations: np.ndarray, mean: np.ndarray, var: np.ndarray, epsilon: float,
                           clip_obs: float, relative: float = STD_FLOOR_RELATIVE,
                           absolute: float = STD_FLOOR_ABSOLUTE, force_error_scale: float = 0.0,
                           hidden: Sequence[int] = ()) -> np.ndarray:
    """THE observation normalisation, training's and a loaded run's:
    ``clip((obs - mean) / normalization_std(...), -clip_obs, clip_obs)``, with
    ``force_error_scale = s > 0`` the force columns ``clip(asinh((f - f̄) / s), -clip_obs, clip_obs)``,
    and the `hidden` columns 0 (see the module docstring).

    Args:
        observations: ``(..., size)`` in the observation's units.
        mean, var: ``(size,)`` running statistics.
        epsilon: added to the variances [-]; clip_obs: the bound of the result [-].
        relative, absolute: the floor (:func:`std_floor`).
        force_error_scale: s [N], or 0 for none.
        hidden: the columns the policy does not see (:func:`hidden_columns`), or none.

    Returns:
        float64 (for float64 statistics) of the observations' shape, in [-clip_obs, clip_obs].
    """
    normalized = np.clip((observations - mean) / normalization_std(mean, var, epsilon, relative, absolute),
                         -clip_obs, clip_obs)
    if force_error_scale > 0:
        raw = np.asarray(observations)
        error = raw[..., FORCE_COLUMNS] - raw[..., COMMAND_COLUMNS]
        normalized[..., FORCE_COLUMNS] = np.clip(np.arcsinh(error / force_error_scale), -clip_obs, clip_obs)
    if len(hidden):
        normalized[..., list(hidden)] = 0.0
    return normalized


def unnormalize_observations(normalized: np.ndarray, mean: np.ndarray, var: np.ndarray, epsilon: float,
                             relative: float = STD_FLOOR_RELATIVE, absolute: float = STD_FLOOR_ABSOLUTE,
                             force_error_scale: float = 0.0) -> np.ndarray:
    """The inverse of :func:`normalize_observations` where nothing was clipped (SB3's
    ``unnormalize_obs``): ``normalized * std + mean``, and the force columns ``f̄ + s sinh(.)`` with
    f̄ the command columns' own inverse. A hidden column (normalised to 0) comes back as its mean."""
    raw = normalized * normalization_std(mean, var, epsilon, relative, absolute) + mean
    if force_error_scale > 0:
        raw[..., FORCE_COLUMNS] = (raw[..., COMMAND_COLUMNS]
                                   + force_error_scale * np.sinh(np.asarray(normalized)[..., FORCE_COLUMNS]))
    return raw


@dataclass(frozen=True)
class NormalizationStats:
    """``VecNormalize``'s statistics and settings, frozen (nothing is updated any more).

    Attributes:
        obs_mean, obs_var: running mean and variance of each observation entry (float64, in the
            observation's own units and squared units).
        obs_count: the number of samples behind them [-].
        ret_mean, ret_var, ret_count: the same for the discounted return (scalars).
        norm_obs, norm_reward: whether observations / rewards were normalised.
        clip_obs: normalised observations are clipped to [-clip_obs, clip_obs] [-].
        clip_reward: normalised rewards are clipped to [-clip_reward, clip_reward] [-].
        epsilon: added to the variances before the square root [-].
        gamma: the discount of the return statistics [-].
        std_floor_relative, std_floor_absolute: the floor of the divisor (:func:`std_floor`;
            [-] and the entries' own units).
        force_error_scale: the force-error input's s [N], 0 for none (the module docstring).
        hidden_inputs: the observation blocks the policy does not see (the module docstring).
    """

    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_count: float
    ret_mean: float
    ret_var: float
    ret_count: float
    norm_obs: bool
    norm_reward: bool
    clip_obs: float
    clip_reward: float
    epsilon: float
    gamma: float
    std_floor_relative: float = STD_FLOOR_RELATIVE
    std_floor_absolute: float = STD_FLOOR_ABSOLUTE
    force_error_scale: float = 0.0
    hidden_inputs: Tuple[str, ...] = ()

    @classmethod
    def from_vec_normalize(cls, normalizer: Any) -> "NormalizationStats":
        """The statistics of an SB3 ``VecNormalize`` (flat Box observations only), with its floor
        (a :class:`~cable_comanip_env.learning.learner_envs.FlooredVecNormalize`'s) or, for a plain
        ``VecNormalize``, the default one.

        Raises:
            ValueError: dict observations (several statistics), or non-finite statistics.
        """
        if isinstance(normalizer.obs_rms, dict):
            raise ValueError("VecNormalize of dict observations is not supported (the learners observe flat vectors)")
        return cls.from_dict({
            "format": FORMAT, **{key: getattr(normalizer, key) for key in _FLAGS + _NUMBERS},
            "std_floor_relative": getattr(normalizer, "std_floor_relative", STD_FLOOR_RELATIVE),
            "std_floor_absolute": getattr(normalizer, "std_floor_absolute", STD_FLOOR_ABSOLUTE),
            "force_error": _force_error_block(getattr(normalizer, "force_error_scale", 0.0)),
            "hidden": _hidden_block(getattr(normalizer, "hidden_inputs", ())),
            "obs_rms": {"mean": normalizer.obs_rms.mean, "var": normalizer.obs_rms.var,
                        "count": normalizer.obs_rms.count},
            "ret_rms": {"mean": normalizer.ret_rms.mean, "var": normalizer.ret_rms.var,
                        "count": normalizer.ret_rms.count}})

    @classmethod
    def from_dict(cls, data: Any, source: str = "normalization") -> "NormalizationStats":
        """Validate the JSON form (see the module docstring).

        Every number must be written as one: a string (``"10"``), a bool (``true``), an integer too
        large for a float, inf or NaN is refused, in the lists too. Format 1 (no ``std_floor_*``)
        gets the default floor; format 2 must have both. Formats 1 and 2 have no ``force_error``;
        formats 3 and 4 must have it (null, or the scale with :data:`FORCE_COLUMNS` and
        :data:`COMMAND_COLUMNS` exactly: this version's observation layout). Formats 1-3 have no
        ``hidden``; format 4 must have it (null, or blocks of :data:`HIDEABLE_BLOCKS` with their
        columns exactly).

        Raises:
            ValueError: a key is missing, of the wrong type, not finite or out of range (named,
                with `source`; a :class:`~cable_comanip_env.core.validation.ConfigError`).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a JSON object, got {type(data).__name__}")
        version = data.get("format")
        if isinstance(version, bool) or version not in READ_FORMATS:
            raise ValueError(f"{source}: format={quote(version)}; this version reads formats "
                             f"{', '.join(str(f) for f in READ_FORMATS[:-1])} and {READ_FORMATS[-1]}")
        flags = {}
        for key in _FLAGS:
            if not isinstance(data.get(key), bool):
                raise ValueError(f"{source}: {key} must be true or false, got {quote(data.get(key))}")
            flags[key] = data[key]
        numbers = {key: _number(data, key, source) for key in _NUMBERS}
        for key in ("clip_obs", "clip_reward", "epsilon"):
            if numbers[key] <= 0:
                raise ValueError(f"{source}: {key}={numbers[key]!r} must be > 0")
        if version == 1:
            for key in _FLOORS:
                if key in data:
                    raise ValueError(f"{source}: {key} is not a key of format 1 (write format {FORMAT})")
            floors = {"std_floor_relative": STD_FLOOR_RELATIVE, "std_floor_absolute": STD_FLOOR_ABSOLUTE}
        else:
            floors = {key: _number(data, key, source) for key in _FLOORS}
            for key, value in floors.items():
                if value < 0:
                    raise ValueError(f"{source}: {key}={value!r} must be >= 0")
        if version < 3:
            if "force_error" in data:
                raise ValueError(f"{source}: force_error is not a key of format {version} (write format {FORMAT})")
            force_error_scale = 0.0
        else:
            force_error_scale = _read_force_error(data, source)
        if version < 4:
            if "hidden" in data:
                raise ValueError(f"{source}: hidden is not a key of format {version} (write format {FORMAT})")
            hidden: Tuple[str, ...] = ()
        else:
            hidden = _read_hidden(data, force_error_scale, source)
        obs = _statistics(data, "obs_rms", source)
        ret = _statistics(data, "ret_rms", source)
        mean, var = obs["mean"], obs["var"]
        if mean.ndim != 1 or mean.shape != var.shape or mean.size == 0:
            raise ValueError(f"{source}: obs_rms.mean and obs_rms.var must be equally long, non-empty lists, "
                             f"got shapes {mean.shape} and {var.shape}")
        if force_error_scale > 0 and mean.size <= max(FORCE_COLUMNS + COMMAND_COLUMNS):
            raise ValueError(f"{source}: force_error needs the columns {FORCE_COLUMNS} and {COMMAND_COLUMNS}, "
                             f"but the observation has {mean.size} entries")
        if hidden and mean.size <= max(hidden_columns(hidden)):
            raise ValueError(f"{source}: hidden needs the columns {list(hidden_columns(hidden))}, but the "
                             f"observation has {mean.size} entries")
        if ret["mean"].size != 1 or ret["var"].size != 1:
            raise ValueError(f"{source}: ret_rms.mean and ret_rms.var must be single numbers")
        mean.setflags(write=False)
        var.setflags(write=False)
        return cls(obs_mean=mean, obs_var=var, obs_count=float(obs["count"]),
                   ret_mean=float(ret["mean"].reshape(())), ret_var=float(ret["var"].reshape(())),
                   ret_count=float(ret["count"]), norm_obs=flags["norm_obs"], norm_reward=flags["norm_reward"],
                   clip_obs=numbers["clip_obs"], clip_reward=numbers["clip_reward"], epsilon=numbers["epsilon"],
                   gamma=numbers["gamma"], force_error_scale=force_error_scale, hidden_inputs=hidden, **floors)

    def to_dict(self) -> Dict[str, Any]:
        """The JSON form: plain floats, float64 values exactly (``repr`` round-trips)."""
        return {"format": FORMAT, "norm_obs": self.norm_obs, "norm_reward": self.norm_reward,
                "clip_obs": self.clip_obs, "clip_reward": self.clip_reward, "epsilon": self.epsilon,
                "gamma": self.gamma, "std_floor_relative": self.std_floor_relative,
                "std_floor_absolute": self.std_floor_absolute,
                "force_error": _force_error_block(self.force_error_scale),
                "hidden": _hidden_block(self.hidden_inputs),
                "obs_rms": {"mean": self.obs_mean.tolist(), "var": self.obs_var.tolist(), "count": self.obs_count},
                "ret_rms": {"mean": self.ret_mean, "var": self.ret_var, "count": self.ret_count}}

    def save(self, path: Union[str, Path]) -> None:
        """Write the JSON file."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    @classmethod
    def load(cls, path: Union[str, Path]) -> "NormalizationStats":
        """Read a JSON file written by :meth:`save` (plain JSON: nothing in it can run), with
        :func:`~cable_comanip_env.core.config.read_json` (bounded in size and nesting).

        Raises:
            ValueError: not JSON, too big or too deeply nested, or invalid contents (see
                :meth:`from_dict`); a ``ConfigError`` naming the file.
        """
        return cls.from_dict(read_json(path), source=str(path))

    def normalize_obs(self, observations: np.ndarray) -> np.ndarray:
        """Normalise a batch of observations, ``(n, size)``, with :func:`normalize_observations`
        (as training's ``FlooredVecNormalize.normalize_obs`` does).

        Returns:
            float32 ``(n, size)``; `observations` unchanged if ``norm_obs`` is false.
        """
        if not self.norm_obs:
            return observations
        normalized = normalize_observations(observations, self.obs_mean, self.obs_var, self.epsilon, self.clip_obs,
                                            self.std_floor_relative, self.std_floor_absolute,
                                            self.force_error_scale, hidden_columns(self.hidden_inputs))
        return normalized.astype(np.float32)

    def floor(self) -> np.ndarray:
        """The per-entry floor of the divisor (:func:`std_floor`), in the entries' own units."""
        return std_floor(self.obs_mean, self.std_floor_relative, self.std_floor_absolute)


def _force_error_block(scale: float) -> Optional[Dict[str, Any]]:
    """The file's ``force_error`` value: null, or the scale and the columns it acts on."""
    if not scale > 0:
        return None
    return {"scale": float(scale), "measured": list(FORCE_COLUMNS), "command": list(COMMAND_COLUMNS)}


def _hidden_block(blocks: Sequence[str]) -> Optional[Dict[str, Any]]:
    """The file's ``hidden`` value: null, or the blocks and the columns they cover."""
    if not blocks:
        return None
    return {"blocks": list(blocks), "columns": list(hidden_columns(blocks))}


def _read_hidden(data: Mapping[str, Any], force_error_scale: float, source: str) -> Tuple[str, ...]:
    """A format-4 file's ``hidden``: the blocks (empty for null), checked against their columns."""
    if "hidden" not in data:
        raise ValueError(f"{source}: hidden is missing (null or an object with blocks and columns)")
    block = data["hidden"]
    if block is None:
        return ()
    if not isinstance(block, Mapping) or set(block) != {"blocks", "columns"}:
        raise ValueError(f"{source}: hidden must be null or an object with exactly blocks and columns, "
                         f"got {quote(block)}")
    blocks = check_hidden_inputs(block["blocks"], force_error_scale, f"{source}: hidden.blocks")
    if not blocks:
        raise ValueError(f"{source}: hidden.blocks must name a block (write null for none)")
    if block["columns"] != list(hidden_columns(blocks)):
        raise ValueError(f"{source}: hidden.columns={quote(block['columns'])}; this version's observation layout "
                         f"has those blocks at {list(hidden_columns(blocks))}")
    return blocks


def _read_force_error(data: Mapping[str, Any], source: str) -> float:
    """A format-3 file's ``force_error``: its scale [N] (0 for null), checked against the columns."""
    if "force_error" not in data:
        raise ValueError(f"{source}: force_error is missing (null or an object with scale, measured, command)")
    block = data["force_error"]
    if block is None:
        return 0.0
    if not isinstance(block, Mapping) or set(block) != {"scale", "measured", "command"}:
        raise ValueError(f"{source}: force_error must be null or an object with exactly scale, measured and "
                         f"command, got {quote(block)}")
    for key, columns in (("measured", FORCE_COLUMNS), ("command", COMMAND_COLUMNS)):
        if block[key] != list(columns):
            raise ValueError(f"{source}: force_error.{key}={quote(block[key])}; this version's observation "
                             f"layout has it at {list(columns)}")
    scale = check_force_error_scale(block["scale"], f"{source}: force_error.scale")
    if scale == 0:
        raise ValueError(f"{source}: force_error.scale must be > 0 (write null for none)")
    return scale


def _number(data: Mapping[str, Any], key: str, source: str) -> float:
    """``data[key]`` as a finite float (:func:`~cable_comanip_env.core.validation.strict_number`)."""
    return strict_number(f"{source}: {key}", data.get(key))


def _numbers(value: Any, name: str, source: str) -> np.ndarray:
    """A number or a flat list of numbers as a float64 array (a copy: the source may be live),
    every element checked as :func:`_number` checks one (no strings, no bools)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return np.array([strict_number(f"{source}: {name}[{i}]", item) for i, item in enumerate(value)],
                        dtype=np.float64)
    return np.array(strict_number(f"{source}: {name}", value), dtype=np.float64)


def _statistics(data: Mapping[str, Any], key: str, source: str) -> Dict[str, Any]:
    block = data.get(key)
    if not isinstance(block, Mapping):
        raise ValueError(f"{source}: {key} must be an object with mean, var and count, got {quote(block)}")
    out: Dict[str, Any] = {name: _numbers(block.get(name), f"{key}.{name}", source) for name in ("mean", "var")}
    if (out["var"] < 0).any():
        raise ValueError(f"{source}: {key}.var must be >= 0")
    out["count"] = strict_number(f"{source}: {key}.count", block.get("count"))
    if out["count"] <= 0:
        raise ValueError(f"{source}: {key}.count must be > 0")
    return out

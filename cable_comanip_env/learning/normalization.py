"""The observation normalisation of a trained run as plain data (JSON), not a pickled ``VecNormalize``.

SB3's ``VecNormalize`` keeps running statistics of the observations (and of the discounted
returns) and normalises each observation as ``clip((obs - mean) / sqrt(var + epsilon), -clip_obs,
clip_obs)``. Its own ``save`` pickles the whole object, and unpickling a file can run any code,
so a run directory stores the statistics as JSON instead (``normalization.json``) and
:class:`NormalizationStats` applies them exactly as ``VecNormalize.normalize_obs`` does.

The file (every array a list of floats, written with full float64 precision)::

    {"format": 1,
     "norm_obs": true, "norm_reward": true, "clip_obs": 10.0, "clip_reward": 10.0,
     "epsilon": 1e-08, "gamma": 0.995,
     "obs_rms": {"mean": [...], "var": [...], "count": 6000648.0001},
     "ret_rms": {"mean": 0.0, "var": 1.0, "count": 1.0}}

Only ``obs_rms`` and the observation flags act on a loaded policy; the return statistics are
kept so the file holds everything ``VecNormalize`` had.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Union

import numpy as np

from cable_comanip_env.core.config import read_json
from cable_comanip_env.core.validation import quote, strict_number

#: Version of the ``normalization.json`` layout.
FORMAT = 1
_FLAGS = ("norm_obs", "norm_reward")
_NUMBERS = ("clip_obs", "clip_reward", "epsilon", "gamma")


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

    @classmethod
    def from_vec_normalize(cls, normalizer: Any) -> "NormalizationStats":
        """The statistics of an SB3 ``VecNormalize`` (flat Box observations only).

        Raises:
            ValueError: dict observations (several statistics), or non-finite statistics.
        """
        if isinstance(normalizer.obs_rms, dict):
            raise ValueError("VecNormalize of dict observations is not supported (the learners observe flat vectors)")
        return cls.from_dict({
            "format": FORMAT, **{key: getattr(normalizer, key) for key in _FLAGS + _NUMBERS},
            "obs_rms": {"mean": normalizer.obs_rms.mean, "var": normalizer.obs_rms.var,
                        "count": normalizer.obs_rms.count},
            "ret_rms": {"mean": normalizer.ret_rms.mean, "var": normalizer.ret_rms.var,
                        "count": normalizer.ret_rms.count}})

    @classmethod
    def from_dict(cls, data: Any, source: str = "normalization") -> "NormalizationStats":
        """Validate the JSON form (see the module docstring).

        Every number must be written as one: a string (``"10"``), a bool (``true``), an integer too
        large for a float, inf or NaN is refused, in the lists too.

        Raises:
            ValueError: a key is missing, of the wrong type, not finite or out of range (named,
                with `source`; a :class:`~cable_comanip_env.core.validation.ConfigError`).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a JSON object, got {type(data).__name__}")
        if isinstance(data.get("format"), bool) or data.get("format") != FORMAT:
            raise ValueError(f"{source}: format={quote(data.get('format'))}; this version reads format {FORMAT}")
        flags = {}
        for key in _FLAGS:
            if not isinstance(data.get(key), bool):
                raise ValueError(f"{source}: {key} must be true or false, got {quote(data.get(key))}")
            flags[key] = data[key]
        numbers = {key: _number(data, key, source) for key in _NUMBERS}
        for key in ("clip_obs", "clip_reward", "epsilon"):
            if numbers[key] <= 0:
                raise ValueError(f"{source}: {key}={numbers[key]!r} must be > 0")
        obs = _statistics(data, "obs_rms", source)
        ret = _statistics(data, "ret_rms", source)
        mean, var = obs["mean"], obs["var"]
        if mean.ndim != 1 or mean.shape != var.shape or mean.size == 0:
            raise ValueError(f"{source}: obs_rms.mean and obs_rms.var must be equally long, non-empty lists, "
                             f"got shapes {mean.shape} and {var.shape}")
        if ret["mean"].size != 1 or ret["var"].size != 1:
            raise ValueError(f"{source}: ret_rms.mean and ret_rms.var must be single numbers")
        mean.setflags(write=False)
        var.setflags(write=False)
        return cls(obs_mean=mean, obs_var=var, obs_count=float(obs["count"]),
                   ret_mean=float(ret["mean"].reshape(())), ret_var=float(ret["var"].reshape(())),
                   ret_count=float(ret["count"]), norm_obs=flags["norm_obs"], norm_reward=flags["norm_reward"],
                   clip_obs=numbers["clip_obs"], clip_reward=numbers["clip_reward"], epsilon=numbers["epsilon"],
                   gamma=numbers["gamma"])

    def to_dict(self) -> Dict[str, Any]:
        """The JSON form: plain floats, float64 values exactly (``repr`` round-trips)."""
        return {"format": FORMAT, "norm_obs": self.norm_obs, "norm_reward": self.norm_reward,
                "clip_obs": self.clip_obs, "clip_reward": self.clip_reward, "epsilon": self.epsilon,
                "gamma": self.gamma,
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
        """Normalise a batch of observations, ``(n, size)``, as ``VecNormalize.normalize_obs`` does.

        Returns:
            float32 ``(n, size)``; `observations` unchanged if ``norm_obs`` is false.
        """
        if not self.norm_obs:
            return observations
        normalized = np.clip((observations - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                             -self.clip_obs, self.clip_obs)
        return normalized.astype(np.float32)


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

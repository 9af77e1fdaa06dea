"""Numeric infos (``parallel_env(info_format="numeric")``): numbers and arrays only, fixed keys.

Clients that stack infos into tensors (TorchRL's ``PettingZooWrapper``, some vector envs) refuse
``None``, strings and nested dicts. The numeric form of an agent's info holds the same
quantities as the readable one (see the env card), in the same order, with two changes:

* ``termination_reason`` (None or a name) becomes ``termination_code``, an ``int`` index into
  :data:`~cable_comanip_env.task.termination.TERMINATION_REASONS` (0 = ``"none"``: not terminated);
* ``reward_terms`` (a dict) becomes one float ``reward_term_<name>`` per term the env reports
  (:attr:`NumericInfos.reward_keys`, fixed for an env: the same at every reset and step).

Every other value is a Python ``float``, ``int`` or ``bool`` (NumPy scalars are converted), or a
NumPy array (copied). The keys are the same for both agents, at every reset and step, whether the
episode ends or not (TorchRL stacks them).
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Sequence, Tuple

import numpy as np

from cable_comanip_env.task.termination import TERMINATION_REASONS

#: The values of ``info_format``.
INFO_FORMATS: Tuple[str, ...] = ("readable", "numeric")


class NumericInfos:
    """Turns the env's readable infos into numeric ones; one per env.

    Args:
        reward_terms: the names of the reward terms the env reports (``CableTask.reported_terms``).
        termination_reasons: the reasons by code (``CableTask.termination_reasons``; default the
            built-in ``TERMINATION_REASONS``).
    """

    def __init__(self, reward_terms: Sequence[str], termination_reasons: Sequence[str] = TERMINATION_REASONS):
        self.reward_terms: Tuple[str, ...] = tuple(reward_terms)
        #: The flattened reward-term keys, in the order of :attr:`reward_terms`.
        self.reward_keys: Tuple[str, ...] = tuple(f"reward_term_{name}" for name in self.reward_terms)
        self.termination_reasons: Tuple[str, ...] = tuple(termination_reasons)
        self._codes: Dict[Any, int] = {name: code for code, name in enumerate(self.termination_reasons)}
        self._codes[None] = 0

    def __call__(self, infos: Mapping[str, Mapping[str, Any]]) -> Dict[str, Dict[str, Any]]:
        """The numeric infos of every agent (new dicts; the readable ones are left untouched)."""
        return {agent: self.convert(info) for agent, info in infos.items()}

    def convert(self, info: Mapping[str, Any]) -> Dict[str, Any]:
        """One agent's numeric info.

        Raises:
            ValueError: a value with no numeric form (a programming error of whoever added it to
                the infos: it names the key), an unknown termination reason, missing reward terms.
        """
        out: Dict[str, Any] = {}
        for key, value in info.items():
            if type(value) is float or type(value) is bool:  # nearly every value: the fast path
                out[key] = value
            elif key == "termination_reason":
                code = self._codes.get(value)
                if code is None:
                    raise ValueError(f"unknown termination_reason {str(value)[:60]!r}; expected None or one of "
                                     f"{list(self.termination_reasons[1:])}")
                out["termination_code"] = code
            elif key == "reward_terms":
                missing = [name for name in self.reward_terms if name not in value]
                if missing or len(value) != len(self.reward_terms):
                    raise ValueError(f"reward_terms {sorted(value)[:8]} do not match the env's terms "
                                     f"{list(self.reward_terms)}")
                for name, flat in zip(self.reward_terms, self.reward_keys):
                    out[flat] = float(value[name])
            else:
                out[key] = _numeric(key, value)
        return out


def _numeric(key: str, value: Any) -> Any:
    """A Python bool/int/float or a NumPy array of numbers, or ValueError naming the key."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (np.ndarray, tuple, list)):
        array = np.array(value)  # a copy: the client may keep it
        if array.dtype.kind in "biuf":
            return array
    raise ValueError(f"info {key!r} has no numeric form (a {type(value).__name__}: {str(value)[:60]})")

"""The reward wrappers of :mod:`cable_comanip_env.envs.reward_wrappers` on the batched env.

:func:`wrap_rewards` ``(env, reward, gamma)`` wraps a
:class:`~cable_comanip_env.envs.batched.BatchedCableEnv` with the rules of a training ``reward:``
spec, the same spec ``cable-comanip train`` reads (``configs/hyperparams/ppo.yaml``)::

    env = batched_env(8, "paper_regulation")
    env = wrap_rewards(env, {"weighted_terms": {"position": 5.0, "effort": 0.01},
                             "potential_shaping": {"scale": 1.0},
                             "alive_bonus": {"bonus": 10.0},
                             "termination_penalty": {"penalty": 100.0}}, gamma=0.995)

Copy ``i`` of the result pays the reward of
``learning.learner_envs.make_parallel_env(scenario, overrides, reward, gamma)`` (the parallel env
under the wrapper stack) reset with seed ``s + i`` and then reset without a seed after each
episode: the rule objects are the wrappers' own (:mod:`~cable_comanip_env.envs.reward_rules`, the
one implementation: their validation, defaults and arithmetic), applied in the order of
:data:`REWARD_KEYS`, each agent a payee, on the batch's (N, agents) arrays where the wrappers
give them one copy (so the rewards differ from the single env's only as far as the batched env's
infos do; a test checks every copy's reward, components and term values against the single env
to 1e-12).

Spec
----
``{rule: {argument: value}}`` with the rules of :data:`REWARD_KEYS` and the keyword arguments of
the wrapper function of the same name (``weighted_terms``: the :class:`RewardWeights` fields or
``weights``; ``potential_shaping``: ``scale``, its ``gamma`` is the ``gamma`` argument, the
learner's discount; ``alive_bonus``: ``bonus``; ``precision_bonus``: ``bonus``, ``position_scale``,
``attitude_scale``; ``success_bonus``: ``bonus``, ``once``;
``termination_penalty``: ``penalty``), with the wrappers' defaults. An unknown rule or argument,
or a bad value, raises :class:`~cable_comanip_env.core.validation.ConfigError` (a ``ValueError``)
naming it; nothing is built then and the env is untouched.

Per-copy memory, autoreset and held copies
------------------------------------------
Each rule keeps its memory per copy and agent: the previous clipped action (``action_rate``),
the potential Phi(s) (``potential_shaping``), whether the success bonus was paid (``once``).
On the step where copy ``i`` ends (the batched env's ``SAME_STEP`` autoreset:
``infos[agent]["_final_info"]`` is True in row ``i``) the rules read row ``i`` of
``infos[agent]["final_info"]`` (the old episode's last infos, e.g. its ``storage`` for the shaping
term and its ``termination_code`` for a failure), then start the new episode of row ``i`` from the
step's own infos (the reset infos): Phi from the new episode's first ``storage``, no previous
action, bonus not paid.

``step(actions, hold=)`` holds copies as the batched env does (the vector views' ``NEXT_STEP``
autoreset holds the copies reset on the step before): a held copy does not advance, so the rules
do not step on it (its memory, already that of its new episode, is kept) and its reward and every
``reward_component_<name>`` and ``reward_term_value_<name>`` are 0 (as at a reset).

Infos written (numeric, one (N,) float64 array per key, new dicts: the inner env's are untouched)
------------------------------------------------------------------------------------------------
* ``reward_component_<name>``: the signed contribution of component ``<name>`` to the returned
  reward, the names of the wrappers' ``info["reward_components"]`` (``position``, ``attitude``,
  ``effort``, ``action_rate``, ``tension_band``, ``storage`` from ``weighted_terms``; ``env``,
  the inner env's reward, when ``weighted_terms`` is not in the spec; ``shaping``,
  ``alive_bonus``, ``success_bonus``, ``termination_penalty``). Row ``i`` always explains row
  ``i`` of the returned rewards (also on the step where copy ``i`` ended, whose other info rows
  are the new episode's): ``rewards[agent]`` is exactly the sum of the components, in the order
  of :attr:`BatchedRewardEnv.component_names`.
* ``reward_term_value_<term>`` (``weighted_terms`` only): the unweighted terms
  (``position_error``, ``attitude_error``, ``effort``, ``action_rate``, ``tension_band``,
  ``storage``), the wrappers' ``info["reward_term_values"]`` (team mode: the agents' mean).
* The same keys in ``final_info`` (rows of the copies that ended; zeros elsewhere), so that the
  final infos of an episode are its last step's infos, as in the single env.
* At :meth:`BatchedRewardEnv.reset`: every key, all zeros (no reward is paid at reset; the keys
  stay fixed for clients that stack infos).

Everything else (``num_envs``, ``possible_agents``, ``agents``, ``observation_space()``,
``action_space()``, ``observation_layout()``, ``model``, ``frame_skip``, ``dt``,
``max_episode_steps``, ``state()``, ``config``, ``backend``, ``metadata``, ...) is the wrapped
env's, forwarded; observations, terminations and truncations are passed through unchanged.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from cable_comanip_env.core.params import EnvConfig
from cable_comanip_env.core.validation import ConfigError, quote
from cable_comanip_env.envs import reward_wrappers
from cable_comanip_env.envs.batched import FINAL_INFO, BatchedCableEnv
from cable_comanip_env.envs.reward_rules import (
    ENV_COMPONENT, AliveBonusRule, Arrays, PotentialShapingRule, PrecisionBonusRule, RewardRule, StepArrays,
    SuccessBonusRule,
    TerminationPenaltyRule, WeightedTermsRule, add_contribution, cable_indices, component_names, resolve_weights)
from cable_comanip_env.envs.reward_wrappers import REWARD_KEYS
from cable_comanip_env.task.kernels import clip_finite_commands

#: Prefixes of the info keys written by the wrapper.
COMPONENT_PREFIX, TERM_VALUE_PREFIX = "reward_component_", "reward_term_value_"
#: The info keys the rules read.
_READ_KEYS = ("load_position_error", "load_attitude_error", "storage", "cable_tension", "is_success",
              "termination_code")


# ---------------------------------------------------------------------------------------- spec
def _weighted_terms(config: EnvConfig, arguments: Mapping[str, Any]) -> RewardRule:
    return WeightedTermsRule(config, resolve_weights(config, arguments["weights"], **arguments["keyword_weights"]))


#: Rule name -> builder of the wrappers' rule from the bound arguments of the wrapper function.
_BUILDERS: Dict[str, Callable[[EnvConfig, Mapping[str, Any]], RewardRule]] = {
    "weighted_terms": _weighted_terms,
    "potential_shaping": lambda config, a: PotentialShapingRule(a["gamma"], a["scale"]),
    "alive_bonus": lambda config, a: AliveBonusRule(a["bonus"]),
    "precision_bonus": lambda config, a: PrecisionBonusRule.for_config(config, a["bonus"], a["position_scale"],
                                                                        a["attitude_scale"]),
    "success_bonus": lambda config, a: SuccessBonusRule(a["bonus"], a["once"]),
    "termination_penalty": lambda config, a: TerminationPenaltyRule(a["penalty"]),
}


def parse_spec(config: EnvConfig, reward: Optional[Mapping[str, Any]], gamma: float) -> List[Tuple[str, RewardRule]]:
    """The wrappers' rules of a ``reward:`` spec, in :data:`REWARD_KEYS` order.

    The arguments are bound to the signature of the wrapper function of the same name
    (:func:`~.reward_wrappers.alive_bonus`, ...), so the defaults are the wrappers'; the rule
    classes validate the values.

    Args:
        config: the env's config (the defaults of ``weighted_terms`` and the cables' bands).
        reward: ``{rule: {argument: value}}``, or None for no rule.
        gamma: the learner's discount, ``potential_shaping``'s ``gamma`` (in (0, 1]).

    Raises:
        ConfigError: not a mapping, an unknown rule or argument (with a close-match hint), a
            ``gamma`` inside ``potential_shaping``, a bad value.
    """
    if reward is None:
        return []
    if not isinstance(reward, Mapping):
        raise ConfigError(f"reward must be a mapping of wrapper name -> arguments, got {type(reward).__name__}")
    for key in reward:
        if key not in REWARD_KEYS:
            hint = difflib.get_close_matches(str(key), REWARD_KEYS, n=1)
            raise ConfigError(f"unknown reward wrapper {quote(key)}" + (f"; did you mean {hint[0]!r}?" if hint else "")
                              + f" (known: {list(REWARD_KEYS)})")
    rules = []
    for name in REWARD_KEYS:
        if name not in reward:
            continue
        arguments = reward[name]
        if not isinstance(arguments, Mapping):
            raise ConfigError(f"reward.{name} must be a mapping of arguments, got {quote(arguments)}")
        if name == "potential_shaping":
            if "gamma" in arguments:
                raise ConfigError("reward.potential_shaping.gamma is the learner's gamma; pass gamma instead")
            arguments = {**arguments, "gamma": gamma}
        rules.append((name, _BUILDERS[name](config, _bind(name, arguments))))
    return rules


def _bind(name: str, arguments: Mapping[str, Any]) -> Dict[str, Any]:
    """`arguments` bound to the wrapper function `name` (its defaults applied), or ConfigError."""
    signature = inspect.signature(getattr(reward_wrappers, name))
    parameters = list(signature.parameters.values())[1:]  # after `env`
    named = [p.name for p in parameters if p.kind is not inspect.Parameter.VAR_KEYWORD]
    any_name = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    for key in arguments:
        if not isinstance(key, str) or not (key in named or any_name):
            hint = difflib.get_close_matches(str(key), named, n=1)
            raise ConfigError(f"unknown argument {quote(key)} of reward.{name}"
                              + (f"; did you mean {hint[0]!r}?" if hint else "") + f" (known: {named})")
    bound = signature.bind(None, **arguments)
    bound.apply_defaults()
    return dict(bound.arguments)


# ---------------------------------------------------------------------------------------- the wrapper
def wrap_rewards(env: BatchedCableEnv, reward: Optional[Mapping[str, Mapping[str, Any]]],
                 gamma: float) -> "BatchedRewardEnv":
    """`env` paying the reward of the wrapper stack of a ``reward:`` spec (see the module docstring).

    Args:
        env: the batched env (:func:`~cable_comanip_env.envs.batched.batched_env`).
        reward: ``{rule: {argument: value}}``, rules of :data:`REWARD_KEYS` (applied in that
            order); None or ``{}``: the env's own reward.
        gamma: the learner's discount factor, in (0, 1] (``potential_shaping``'s ``gamma``).

    Raises:
        TypeError: `env` is not a :class:`BatchedCableEnv`.
        ConfigError: a bad spec (see :func:`parse_spec`); `env` is untouched.
    """
    return BatchedRewardEnv(env, reward, gamma)


class BatchedRewardEnv:
    """A :class:`BatchedCableEnv` whose rewards are those of a reward spec's wrapper stack.

    The interface is the wrapped env's (every attribute is forwarded); :meth:`reset` and
    :meth:`step` add the numeric info keys of the module docstring and :meth:`step` returns the
    shaped rewards.

    Attributes:
        env: the wrapped batched env.
        rules: the names of the spec's rules, in the order they are applied.
        component_names: the ``reward_component_<name>`` names, in the order they are summed.
        term_names: the ``reward_term_value_<name>`` names (empty without ``weighted_terms``).
    """

    def __init__(self, env: BatchedCableEnv, reward: Optional[Mapping[str, Mapping[str, Any]]], gamma: float):
        if not isinstance(env, BatchedCableEnv):
            raise TypeError(f"wrap_rewards wraps a BatchedCableEnv (cable_comanip_env.batched_env), got "
                            f"{type(env).__name__}; give every rule in one reward spec")
        parsed = parse_spec(env.config, reward, gamma)
        self.env = env
        self._rules: List[RewardRule] = [rule for _, rule in parsed]
        # Each agent a payee of its own robot and cable.
        cables = [cable_indices(env.config, (agent,)) for agent in env.possible_agents]
        self._memories: List[Arrays] = [rule.memory(env.num_envs, cables) for rule in self._rules]
        self.rules: Tuple[str, ...] = tuple(name for name, _ in parsed)
        self.component_names: Tuple[str, ...] = component_names(self._rules)
        self.term_names: Tuple[str, ...] = next((r.term_names for r in self._rules if r.term_names), ())

    # ------------------------------------------------------------------ API
    def reset(self, seed: Any = None, options: Optional[dict] = None):
        """The wrapped env's :meth:`~BatchedCableEnv.reset`; every rule starts every copy's episode."""
        observations, infos = self.env.reset(seed=seed, options=options)
        self._start(np.ones(self.env.num_envs, bool), infos)
        zero = np.zeros(self.env.num_envs)
        keys = self._keys()
        return observations, {agent: {**info, **{key: zero.copy() for key in keys}} for agent, info in infos.items()}

    def step(self, actions: Mapping[str, Any], hold: Optional[np.ndarray] = None):
        """The wrapped env's :meth:`~BatchedCableEnv.step` with the shaped rewards and their components.

        Args:
            actions: ``{agent: (N, 3)}``, as the wrapped env's.
            hold: optional (N,) bool, the copies that do not advance (as the wrapped env's; the
                rules do not step on them, and their rewards and reward infos are 0).

        Raises:
            ValueError, RuntimeError: as the wrapped env's (bad actions or `hold`, no reset);
                nothing changes.
        """
        observations, rewards, terminations, truncations, infos = self.env.step(actions, hold=hold)
        if not self._rules:
            return observations, rewards, terminations, truncations, infos
        agents, n = self.env.possible_agents, self.env.num_envs
        active = np.ones(n, bool) if hold is None else ~np.asarray(hold, bool)  # the wrapped env checked it
        ended = infos[agents[0]].get("_" + FINAL_INFO)
        ended = np.zeros(n, bool) if ended is None else np.asarray(ended, bool)
        data = self._step_arrays(actions, terminations, infos, ended)
        components: List[Dict[str, Any]] = [{ENV_COMPONENT: np.array(rewards[a], np.float64)} for a in agents]
        term_values: List[Dict[str, Any]] = [{} for _ in agents]
        for rule, memory in zip(self._rules, self._memories):
            contribution = rule.step(memory, data, active)
            for k in range(len(agents)):
                contributed, terms = contribution.of(k)
                components[k] = add_contribution(components[k], contributed, rule.replaces)
                if terms is not None:
                    term_values[k] = terms
        if ended.any():
            self._start(ended, infos)

        def paid(value: np.ndarray) -> np.ndarray:  # a new (N,) array, 0 in the held copies
            return np.array(value, np.float64) if hold is None else np.where(active, value, 0.0)

        out_rewards, out_infos = {}, {}
        for k, agent in enumerate(agents):
            written = {COMPONENT_PREFIX + name: paid(value) for name, value in components[k].items()}
            written.update({TERM_VALUE_PREFIX + name: paid(value) for name, value in term_values[k].items()})
            # The sum of the components, in their order (the wrappers' sum).
            out_rewards[agent] = sum(written[COMPONENT_PREFIX + name] for name in components[k])
            info = {**infos[agent], **written}
            final = infos[agent].get(FINAL_INFO)
            if final is not None:
                info[FINAL_INFO] = {**final, **{key: np.where(ended, value, 0.0) for key, value in written.items()}}
            out_infos[agent] = info
        return observations, out_rewards, terminations, truncations, out_infos

    def observation_space(self, agent: str) -> Any:
        """One copy's observation space of `agent` (the wrapped env's)."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        """One copy's action space of `agent` (the wrapped env's)."""
        return self.env.action_space(agent)

    def state(self) -> np.ndarray:
        """Every copy's full state (the wrapped env's)."""
        return self.env.state()

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()

    @property
    def unwrapped(self) -> BatchedCableEnv:
        """The wrapped batched env."""
        return self.env

    def __getattr__(self, name: str) -> Any:
        # Everything else is the wrapped env's; dunders and `env` itself (before __init__ set it,
        # e.g. while unpickling) are not forwarded.
        if name == "env" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def __repr__(self) -> str:
        return f"BatchedRewardEnv({list(self.rules)}, {self.env!r})"

    # ------------------------------------------------------------------ internals
    def _keys(self) -> List[str]:
        return ([COMPONENT_PREFIX + name for name in self.component_names]
                + [TERM_VALUE_PREFIX + name for name in self.term_names])

    def _start(self, rows: np.ndarray, infos: Mapping[str, Mapping[str, Any]]) -> None:
        """Every rule starts the episodes of the copies `rows` from the (reset) `infos`."""
        storage = np.stack([np.asarray(infos[a]["storage"], np.float64) for a in self.env.possible_agents], axis=1)
        for rule, memory in zip(self._rules, self._memories):
            rule.start(memory, rows, storage)

    def _step_arrays(self, actions: Mapping[str, Any], terminations: Mapping[str, np.ndarray],
                     infos: Mapping[str, Mapping[str, Any]], ended: np.ndarray) -> StepArrays:
        """The rules' (N, agents) arrays of a step: the step's infos, with the old episode's final
        infos in the rows that ended, the clipped actions and the flags."""
        agents = self.env.possible_agents
        read = [self._read(infos[a], ended) for a in agents]

        def column(key: str, dtype: Any = np.float64) -> np.ndarray:
            return np.stack([np.asarray(values[key], dtype) for values in read], axis=1)

        terminated = np.stack([np.asarray(terminations[a], bool) for a in agents], axis=1)
        clipped = tensions = None
        if any("actions" in rule.reads or "tensions" in rule.reads for rule in self._rules):  # (N, agents, 1, ...)
            clipped = np.stack([np.asarray(actions[a], np.float64) for a in agents], axis=1)  # a new array
            clip_finite_commands(clipped)  # the env's own clip (it refused non-finite actions already)
            clipped, tensions = clipped[:, :, None], column("cable_tension")[:, :, None]
        return StepArrays(column("load_position_error"), column("load_attitude_error"), column("storage"),
                          column("is_success", bool), terminated, terminated & (column("termination_code") != 0),
                          clipped, tensions)

    @staticmethod
    def _read(info: Mapping[str, Any], ended: np.ndarray) -> Arrays:
        """The infos the rules read: the step's, with the old episode's final infos in the rows that ended."""
        final = info.get(FINAL_INFO)
        if final is None or not ended.any():
            return {key: np.asarray(info[key]) for key in _READ_KEYS}
        return {key: np.where(ended, final[key], info[key]) for key in _READ_KEYS}


__all__ = ["BatchedRewardEnv", "COMPONENT_PREFIX", "REWARD_KEYS", "TERM_VALUE_PREFIX", "parse_spec", "wrap_rewards"]

"""RL-Zoo style hyperparameter files (``configs/hyperparams/<algo>.yaml``), strictly read.

A file maps a learner name (``slave-only``, ``master-only``, ``centralized``, ``shared``,
``mappo``, and the residual learners ``residual-shared``, ``residual-mappo``, ``residual-slave-only``,
``residual-master-only``) to its entry; YAML anchors share a ``default``. An entry's own keys are in :data:`ENTRY_KEYS`;
every other key is a keyword of the SB3 algorithm's constructor and is checked against its
signature (a misspelt key is an error that suggests the closest name).
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Tuple, Union

from cable_comanip_env.core.config import read_yaml, scenario_directories
from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.core.validation import _finite, quote
from cable_comanip_env.envs.communication import check_delay
from cable_comanip_env.envs.residual import check_residual
from cable_comanip_env.envs.reward_wrappers import REWARD_KEYS  # the reward section's keys, in the order applied
from cable_comanip_env.learning.algorithms import algorithm_class
from cable_comanip_env.learning.curriculum import Curriculum, check_curriculum
from cable_comanip_env.learning.normalization import check_force_error_scale, check_hidden_inputs

#: The learners that act on the robots' commands directly.
BASE_KINDS = ("slave-only", "master-only", "centralized", "shared", "mappo")
#: Residual learners: the base learner's robots add a bounded learned correction to their own
#: admittance command (:mod:`cable_comanip_env.envs.residual`); ``residual_scale`` bounds it.
RESIDUAL_KINDS = ("residual-shared", "residual-slave-only", "residual-master-only", "residual-mappo")
#: Base learners in which every robot is one slot of one shared policy (two SB3 timesteps per env step).
SLOT_KINDS = ("shared", "mappo")
#: Base learners whose critic also sees the env's ``state()`` during training (centralized training,
#: decentralized execution: :mod:`cable_comanip_env.learning.centralized_critic`). PPO only: the critic
#: is an ``ActorCriticPolicy``'s value head, which SAC's policies do not have.
CRITIC_STATE_KINDS = ("mappo",)
#: Learner names, as ``cable-comanip train --env`` takes them.
ENV_KINDS = BASE_KINDS + RESIDUAL_KINDS
#: Keys of an entry that are not algorithm keywords.
ENTRY_KEYS = ("n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs", "env_kwargs", "reward", "eval",
              "residual_scale", "frame_stack", "communication_delay", "curriculum", "stagger_starts")
#: Algorithm keywords that may be a schedule over the budget, written as RL Zoo writes it:
#: ``lin_<initial>`` decays linearly from ``<initial>`` at the start to 0 at the end (SB3's
#: ``progress_remaining``; ``learning_rate: lin_3.0e-4``).
SCHEDULE_KEYS = ("learning_rate", "clip_range")
_LINEAR = re.compile(r"lin_([0-9.eE+-]+)")
#: The longest observation history a policy may see (``frame_stack``).
MAX_FRAME_STACK = 32
#: The correction bound of a residual learner when its entry gives none (30 % of the acceleration limit).
DEFAULT_RESIDUAL_SCALE = 0.3


def base_kind(env_kind: str) -> str:
    """The learner whose env and policy shape a learner has: ``residual-shared`` -> ``shared``."""
    return env_kind[len("residual-"):] if env_kind in RESIDUAL_KINDS else env_kind


def residual_agents(env_kind: str, team: Sequence[str] = AGENTS) -> Tuple[str, ...]:
    """The robots of `team` (robot 0 the master) that act residually in a learner (none for the
    base learners): every robot for the slot learners, every slave for ``residual-slave-only``."""
    if env_kind not in RESIDUAL_KINDS:
        return ()
    kind = base_kind(env_kind)
    if kind in SLOT_KINDS:
        return tuple(team)
    return tuple(team[1:]) if kind == "slave-only" else (team[0],)


def agent_slots(env_kind: str, num_robots: int = 2) -> int:
    """SB3 slots (timesteps) per env copy (per env step): one per robot for the slot learners, one
    per slave for ``slave-only`` on a team of more than two (every slave learns), else 1."""
    kind = base_kind(env_kind)
    if kind in SLOT_KINDS:
        return num_robots
    return num_robots - 1 if kind == "slave-only" and num_robots > 2 else 1
EVAL_KEYS = ("freq", "episodes")
#: Bound of budgets and evaluation periods (SB3 timesteps): beyond any training this package runs.
MAX_COUNT = 10 ** 12
#: Bound of ``n_envs`` (each copy is a MuJoCo model in memory).
MAX_ENVS = 1024
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
#: The SB3 policies an entry may name: the learners observe flat vectors (no images, no dicts).
POLICIES = ("MlpPolicy",)
#: Widest hidden layer of ``net_arch`` [units]; with :data:`MAX_LAYERS` it bounds the network
#: before anything is allocated (``net_arch: [100000, 100000]`` would be 40 GB of float32).
MAX_LAYER_WIDTH = 4096
#: Most hidden layers of one ``net_arch`` branch.
MAX_LAYERS = 16
#: The ``policy_kwargs`` an entry may set, per algorithm, and what each takes (the others, such as
#: ``features_extractor_class`` or ``optimizer_class``, name code and are refused):
#: ``net_arch`` (a list of layer widths, or ``{pi: [...], vf: [...]}`` / ``{pi: [...], qf: [...]}``),
#: ``activation_fn`` (one of :data:`_ACTIVATIONS`), ``log_std_init`` (a number in [-20, 2]),
#: ``clip_mean`` (a number in (0, 100]), ``n_critics`` (1..10) and the true/false flags.
POLICY_KWARGS = {
    "ppo": ("net_arch", "activation_fn", "log_std_init", "ortho_init", "full_std", "use_expln", "squash_output",
            "share_features_extractor"),
    "sac": ("net_arch", "activation_fn", "log_std_init", "use_expln", "clip_mean", "n_critics",
            "share_features_extractor"),
}
#: The keys of a dict ``net_arch``: the actor's branch and the critic's (value function or Q-function).
NET_ARCH_KEYS = {"ppo": ("pi", "vf"), "sac": ("pi", "qf")}
_POLICY_FLAGS = ("ortho_init", "full_std", "use_expln", "squash_output", "share_features_extractor")


@dataclass
class Hyperparams:
    """One learner's entry of a hyperparameter file.

    Attributes:
        algo: ``ppo`` or ``sac``.
        env_kind: one of :data:`ENV_KINDS`.
        n_envs: env copies in the vector env (``shared``, ``mappo``: parallel-env copies, two slots each).
        n_timesteps: default training budget (SB3 timesteps; agent-steps for ``shared``, ``mappo``).
        normalize: ``VecNormalize`` keyword arguments, or None for no normalisation.
        policy: SB3 policy name (``MlpPolicy``).
        policy_kwargs: SB3 ``policy_kwargs`` (``activation_fn`` as a name).
        algo_kwargs: the remaining keywords of the SB3 algorithm (``gamma``, ``n_steps``, ...).
        env_kwargs: config overrides applied to the scenario for training and evaluation.
        reward: reward wrapper specs, ``{wrapper name: keyword arguments}``.
        eval_freq: periodic evaluation every this many SB3 timesteps (0: never).
        eval_episodes: episodes per periodic evaluation.
        residual_scale: a residual learner's correction bound (a fraction of the acceleration
            limit, in (0, 2]); 0 for the base learners.
        frame_stack: the policy sees its robot's last ``frame_stack`` (normalised) observations,
            oldest first, zeros before the episode's first (SB3's ``VecFrameStack``); 1: the
            current one only. Each robot's history is its own: still communication-less.
        communication_delay: None (the default: communication-less), or the latency [control
            steps] of the opt-in channel through which each robot also receives the other's
            observation (:mod:`cable_comanip_env.envs.communication`).
        curriculum: None, or the schedules of the training task's start distribution and internal
            force over the budget (:mod:`cable_comanip_env.learning.curriculum`); validation and
            comparisons always use the scenario itself.
        stagger_starts: spread the training copies' episodes over the episode's phases (the
            batched env's ``stagger_starts``: copy ``i``'s first episode is truncated early), so
            that a rollout of a few steps of many copies is not one phase of every episode at
            once. Training on the batched env only; validation is unaffected.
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
    residual_scale: float = 0.0
    frame_stack: int = 1
    communication_delay: Optional[int] = None
    curriculum: Optional[Curriculum] = None
    stagger_starts: bool = False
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
                "reward": copy.deepcopy(self.reward), "eval": {"freq": self.eval_freq, "episodes": self.eval_episodes},
                **({"residual_scale": self.residual_scale} if self.env_kind in RESIDUAL_KINDS else {}),
                **({"frame_stack": self.frame_stack} if self.frame_stack > 1 else {}),
                **({"communication_delay": self.communication_delay} if self.communication_delay is not None else {}),
                **({"curriculum": self.curriculum.to_dict()} if self.curriculum is not None else {}),
                **({"stagger_starts": True} if self.stagger_starts else {})}

    def sb3_algo_kwargs(self) -> Dict[str, Any]:
        """``algo_kwargs`` for the SB3 constructor: a ``lin_<initial>`` schedule (:data:`SCHEDULE_KEYS`)
        as SB3's ``LinearSchedule(initial, 0, 1)``, every other value as written."""
        kwargs = dict(self.algo_kwargs)
        for key in SCHEDULE_KEYS:
            initial = linear_schedule_start(key, kwargs.get(key))
            if initial is not None:
                from stable_baselines3.common.utils import LinearSchedule  # SB3: the train extra

                kwargs[key] = LinearSchedule(initial, 0.0, 1.0)
        return kwargs

    def sb3_policy_kwargs(self) -> Dict[str, Any]:
        """``policy_kwargs`` with ``activation_fn`` resolved to the torch module class."""
        kwargs = dict(self.policy_kwargs)
        if "activation_fn" in kwargs:
            # torch is optional (the train extra); the CLI imports this module without it.
            import torch.nn as nn

            classes = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
            kwargs["activation_fn"] = classes[kwargs["activation_fn"]]
        return kwargs


def linear_schedule_start(key: str, value: Any) -> Optional[float]:
    """The initial value of a ``lin_<initial>`` schedule of `key`, or None for a plain value.

    Raises:
        ConfigError: a string that is not ``lin_`` and a positive finite number.
    """
    if not isinstance(value, str):
        return None
    match = _LINEAR.fullmatch(value)
    try:
        initial = float(match.group(1)) if match else math.nan
    except ValueError:
        initial = math.nan
    if not (math.isfinite(initial) and 0.0 < initial < 1e3):
        raise ConfigError(f"{key}={quote(value)}: expected a number or a linear schedule 'lin_<initial>' with a "
                          f"positive initial value below 1000 (e.g. 'lin_3.0e-4')")
    return initial


def hyperparams_path(algo: str) -> Path:
    """The shipped file of `algo` (``configs/hyperparams/<algo>.yaml``)."""
    for directory in scenario_directories():
        path = directory / "hyperparams" / f"{algo}.yaml"
        if path.is_file():
            return path
    raise ConfigError(f"no hyperparameter file for algo {quote(algo)} (looked for hyperparams/{algo}.yaml)")


def load_hyperparams(algo: str, env_kind: str, path: Union[str, Path, None] = None) -> Hyperparams:
    """Read `env_kind`'s entry for `algo` from `path` (default: the shipped file).

    Raises:
        ConfigError: unknown learner, missing entry, unknown or invalid key.
    """
    algorithm_class(algo)  # an unknown algo is refused before any file is read
    if env_kind not in ENV_KINDS:
        raise ConfigError(f"unknown learner {quote(env_kind)}; expected one of {list(ENV_KINDS)}")
    path = Path(path) if path is not None else hyperparams_path(algo)
    tree = read_yaml(path)
    if env_kind not in tree:
        entries = sorted(str(k) for k in tree if k != "default")
        raise ConfigError(f"{path} has no entry {quote(env_kind)} (entries: {quote(entries)})")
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
            raise ConfigError(f"unknown key {quote(key)}" + (f"; did you mean {hint[0]!r}?" if hint else ""))
    for key in ("seed", "tensorboard_log", "verbose", "device"):
        if key in algo_kwargs:
            raise ConfigError(f"{quote(key)} is set by `cable-comanip train`, not by the hyperparameter file")
    normalize = entry.get("normalize", False)
    if normalize is True:
        normalize = {}
    if normalize is not False and not isinstance(normalize, dict):
        raise ConfigError("normalize must be true, false or a mapping of VecNormalize arguments, "
                          f"got {quote(normalize)}")
    if normalize is not False and "force_error_scale" in normalize and \
            check_force_error_scale(normalize["force_error_scale"]) > 0 and base_kind(env_kind) == "centralized":
        raise ConfigError("normalize.force_error_scale: the centralized learner's input is the state, which has no "
                          "command f̄_i to take the cable force's error against")
    if normalize is not False and "hidden_inputs" in normalize:
        scale = check_force_error_scale(normalize.get("force_error_scale", 0.0))
        if check_hidden_inputs(normalize["hidden_inputs"], scale) and base_kind(env_kind) == "centralized":
            raise ConfigError("normalize.hidden_inputs: the centralized learner's input is the state, which has no "
                              "agent observation blocks to hide")
    policy = entry.get("policy", "MlpPolicy")
    if policy not in POLICIES:
        raise ConfigError(f"policy={quote(policy)}: expected {' or '.join(repr(p) for p in POLICIES)} (the learners "
                          "observe flat vectors)")
    policy_kwargs = check_policy_kwargs(algo, entry.get("policy_kwargs") or {})
    reward = entry.get("reward") or {}
    if not isinstance(reward, dict):
        raise ConfigError("reward must be a mapping of wrapper name -> arguments")
    for key, value in reward.items():
        if key not in REWARD_KEYS:
            hint = difflib.get_close_matches(str(key), REWARD_KEYS, n=1)
            raise ConfigError(f"unknown reward wrapper {quote(key)}" + (f"; did you mean {hint[0]!r}?" if hint else "")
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
    residual_scale = 0.0
    if env_kind in RESIDUAL_KINDS:
        residual_scale = entry.get("residual_scale", DEFAULT_RESIDUAL_SCALE)
        try:
            residual_scale, _ = check_residual(residual_scale, residual_agents(env_kind), AGENTS)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    elif "residual_scale" in entry:
        raise ConfigError(f"residual_scale is for the residual learners {list(RESIDUAL_KINDS)}, not {env_kind!r}")
    if base_kind(env_kind) in CRITIC_STATE_KINDS:
        _check_critic_state_entry(algo, env_kind, entry)
    communication_delay = entry.get("communication_delay")
    if communication_delay is not None:
        if base_kind(env_kind) == "centralized":
            raise ConfigError("communication_delay: the centralized learner sees the whole state already")
        try:
            communication_delay = check_delay(communication_delay)
        except ValueError as error:
            raise ConfigError(str(error)) from None
    curriculum = check_curriculum(entry.get("curriculum"))
    if curriculum is not None and curriculum.internal_force is not None and base_kind(env_kind) == "centralized":
        raise ConfigError("curriculum.internal_force: the centralized learner observes t_L in its state, whose "
                          "bounds are the scenario's; use start_spread only")
    stagger_starts = entry.get("stagger_starts", False)
    if not isinstance(stagger_starts, bool):
        raise ConfigError(f"stagger_starts={quote(stagger_starts)} must be true or false")
    hyperparams = Hyperparams(
        algo=algo, env_kind=env_kind,
        n_envs=whole_number("n_envs", entry.get("n_envs", 1), 1, MAX_ENVS),
        n_timesteps=whole_number("n_timesteps", entry.get("n_timesteps", 1_000_000), 1),
        normalize=None if normalize is False else normalize,
        policy=policy, policy_kwargs=policy_kwargs, algo_kwargs=algo_kwargs,
        env_kwargs=env_kwargs, reward=reward,
        eval_freq=whole_number("eval.freq", evaluation.get("freq", 0)),
        eval_episodes=whole_number("eval.episodes", evaluation.get("episodes", 5), 1),
        residual_scale=residual_scale,
        frame_stack=whole_number("frame_stack", entry.get("frame_stack", 1), 1, MAX_FRAME_STACK),
        communication_delay=communication_delay, curriculum=curriculum, stagger_starts=stagger_starts,
        source=source)
    for key in SCHEDULE_KEYS:
        linear_schedule_start(key, algo_kwargs.get(key))  # a bad schedule is refused here, not in SB3
    gamma = algo_kwargs.get("gamma", 0.99)
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 < gamma <= 1.0:
        raise ConfigError(f"gamma={quote(gamma)} must be a number in (0, 1]")
    return hyperparams


def check_policy_kwargs(algo: str, policy_kwargs: Any) -> Dict[str, Any]:
    """An entry's ``policy_kwargs``, checked: only the keys of :data:`POLICY_KWARGS` for `algo`,
    each of the kind it takes; ``net_arch`` at most :data:`MAX_LAYERS` layers of 1 to
    :data:`MAX_LAYER_WIDTH` units per branch. Nothing is built (the parameter count, which needs the
    learner's spaces, is checked by :func:`~cable_comanip_env.learning.run_format.check_policy_size`).

    Returns:
        A copy with numbers as numbers (``log_std_init: "-3"`` as -3.0).

    Raises:
        ConfigError: not a mapping, an unknown key, a bad value; naming ``policy_kwargs.<key>``.
    """
    if not isinstance(policy_kwargs, dict):
        raise ConfigError(f"policy_kwargs must be a mapping, got {quote(policy_kwargs)}")
    allowed = POLICY_KWARGS[algo]
    checked: Dict[str, Any] = {}
    for key, value in policy_kwargs.items():
        name = f"policy_kwargs.{key}"
        if key not in allowed:
            hint = difflib.get_close_matches(str(key), allowed, n=1)
            raise ConfigError(f"unknown policy_kwargs key {quote(key)}" + (f"; did you mean {hint[0]!r}?" if hint else
                              f" (an {algo} entry takes {', '.join(allowed)})"))
        if key == "net_arch":
            checked[key] = _net_arch(algo, value)
        elif key == "activation_fn":
            if value not in _ACTIVATIONS:
                raise ConfigError(f"{name}={quote(value)}; expected one of {list(_ACTIVATIONS)}")
            checked[key] = value
        elif key in _POLICY_FLAGS:
            if not isinstance(value, bool):
                raise ConfigError(f"{name}={quote(value)} must be true or false")
            checked[key] = value
        elif key == "log_std_init":
            checked[key] = _finite(name, value, limit=20.0)
            if checked[key] > 2.0:
                raise ConfigError(f"{name}={checked[key]:g} must be at most 2 (a standard deviation of e^2)")
        elif key == "clip_mean":
            checked[key] = _finite(name, value, limit=100.0)
            if checked[key] <= 0:
                raise ConfigError(f"{name}={checked[key]:g} must be > 0")
        elif key == "n_critics":
            checked[key] = whole_number(name, value, 1, 10)
    return checked


def _net_arch(algo: str, value: Any) -> Any:
    """``net_arch`` checked (see :func:`check_policy_kwargs`): a list, or a dict of the branches."""
    if isinstance(value, dict):
        keys = NET_ARCH_KEYS[algo]
        for key in value:
            if key not in keys:
                raise ConfigError(f"policy_kwargs.net_arch: unknown key {quote(key)}; an {algo} net_arch takes "
                                  f"{' and '.join(keys)}")
        return {key: _layers(f"policy_kwargs.net_arch.{key}", layers) for key, layers in value.items()}
    return _layers("policy_kwargs.net_arch", value)


def _layers(name: str, value: Any) -> list:
    if not isinstance(value, list):
        raise ConfigError(f"{name} must be a list of layer widths (e.g. [64, 64]), got {quote(value)}")
    if len(value) > MAX_LAYERS:
        raise ConfigError(f"{name} has {len(value)} layers (at most {MAX_LAYERS})")
    return [whole_number(f"{name}[{i}]", width, 1, MAX_LAYER_WIDTH) for i, width in enumerate(value)]


def _check_critic_state_entry(algo: str, env_kind: str, entry: Dict[str, Any]) -> None:
    """What a centralized-critic learner (``mappo``) cannot take: another algorithm or policy, an
    observation history (``VecFrameStack`` would stack the critic's state too), the channel.

    Raises:
        ConfigError: naming the key.
    """
    if algo != "ppo":
        raise ConfigError(f"{env_kind} trains a centralized critic (an ActorCriticPolicy's value head): PPO only, "
                          f"not {algo!r}")
    if entry.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ConfigError(f"{env_kind}: policy={quote(entry.get('policy'))}; the centralized-critic learner builds "
                          f"its own MLP policy (policy: MlpPolicy, shaped by policy_kwargs)")
    if entry.get("frame_stack", 1) != 1:
        raise ConfigError(f"{env_kind}: frame_stack is not supported (the stack would mix the critic's state into "
                          f"the actor's history); use the shared learner for an observation history")
    if entry.get("communication_delay") is not None:
        raise ConfigError(f"{env_kind} is communication-less by design: communication_delay is not supported")


def whole_number(name: str, value: Any, minimum: int = 0, maximum: int = MAX_COUNT) -> int:
    """`value` as an int in `minimum`..`maximum`; a float is accepted if whole (``2.0e+6``: YAML
    needs the decimal point for exponents).

    Raises:
        ConfigError: not a number (booleans are not), not whole, out of range; naming `name`.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}={quote(value)} is not a number")
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise ConfigError(f"{name}={quote(value)} must be a whole number")
    if not minimum <= value <= maximum:
        raise ConfigError(f"{name}={quote(value)} must be a whole number in {minimum:,}..{maximum:,}")
    return int(value)

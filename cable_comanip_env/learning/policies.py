"""Trained models as policies of the parallel env, for evaluation and the comparison.

A :class:`LearnedPolicy` turns an SB3 model of any learner into the evaluation contract
``observations dict -> actions dict`` on the parallel env (see :mod:`cable_comanip_env.analysis.rollout`):

* ``slave-only`` / ``master-only``: the model acts for its robot from that robot's own
  observation; the other robot runs the admittance baseline, as in training;
* ``shared``: the one model acts for both robots, each from its own padded, id-tagged
  observation (:func:`~cable_comanip_env.envs.shared_observations.pad_and_tag`: one policy per role, any team);
* ``mappo``: as ``shared``, from each robot's own observation only: the model was trained on
  ``concat(observation, state())`` with a critic that reads the state
  (:mod:`~cable_comanip_env.learning.centralized_critic`), and its actor reads only the first part;
  at execution the state part is NaN, so an actor that read it would act NaN (decentralized execution);
* ``centralized``: the model acts for both from the env's full ``state()`` (the oracle).

Actions are the model's deterministic ones (the mean of a Gaussian policy). Observations are
normalised with the run's saved ``VecNormalize`` statistics, frozen.

:func:`load_run` loads a run directory without unpickling anything (see
:mod:`~cable_comanip_env.learning.run_format`); old-format runs only with ``trust=True``.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Union

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecNormalize
from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

from baselines import AdmittancePolicy
from cable_comanip_env.envs.communication import Channel
from cable_comanip_env.envs.residual import residual_command
from cable_comanip_env.envs.shared_observations import ROLES, pad_and_tag
from cable_comanip_env.core.config import load_config, read_yaml
from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.core.validation import quote
from cable_comanip_env.learning.algorithms import ALGORITHMS, algorithm_class
from cable_comanip_env.learning.hyperparams import (
    CRITIC_STATE_KINDS,
    DEFAULT_RESIDUAL_SCALE,
    ENV_KINDS,
    SLOT_KINDS,
    base_kind,
    entry_from_dict,
    residual_agents,
)
from cable_comanip_env.learning.learner_envs import learner_policy, learner_spaces
from cable_comanip_env.learning.normalization import NormalizationStats
from cable_comanip_env.learning.run_format import (PARTNER_DIR, PICKLE_FILES, POLICY_FILE, load_policy, read_metadata,
                                                   run_file, run_format)


class LearnedPolicy:
    """An SB3 model as a parallel-env policy.

    Args:
        model: the SB3 model or policy (anything with ``predict(obs, deterministic=True)`` and
            ``observation_space``).
        env_kind: the learner it was trained as (:data:`~.hyperparams.ENV_KINDS`).
        normalizer: the run's observation normalisation (a ``VecNormalize``, a
            :class:`~cable_comanip_env.learning.normalization.NormalizationStats`: anything with
            ``normalize_obs``), or None.
        residual_scale: a residual learner's correction bound (its entry's ``residual_scale``):
            its robots act ``clip(admittance + residual_scale * policy, -1, 1)`` from their own
            observations, as in training (:mod:`cable_comanip_env.envs.residual`).
        frame_stack: the observation history the model sees (its entry's ``frame_stack``).
        communication_delay: the communication channel the model was trained with (its entry's
            ``communication_delay``; :mod:`cable_comanip_env.envs.communication`), or None.
        partner: a per-robot learner's trained partner (a :class:`LearnedPolicy` of the other
            robot's per-robot learner, ``cable-comanip train --partner``), which flies the other
            robot instead of the admittance baseline, as in training; None: the baseline.
    """

    def __init__(self, model: Any, env_kind: str, normalizer: Any = None, residual_scale: float = 0.0,
                 frame_stack: int = 1, communication_delay: Optional[int] = None,
                 partner: Optional["LearnedPolicy"] = None):
        if env_kind not in ENV_KINDS:
            raise ConfigError(f"unknown learner {quote(env_kind)}; expected one of {list(ENV_KINDS)}")
        self.model = model
        self.env_kind = env_kind
        self.normalizer = normalizer
        self.residual_agents = residual_agents(env_kind)
        self.residual_scale = (residual_scale or DEFAULT_RESIDUAL_SCALE) if self.residual_agents else 0.0
        #: How many of each robot's last (normalised) observations the model sees (``frame_stack``).
        self.frame_stack = frame_stack
        #: The communication channel's latency [control steps] the model was trained with, or None.
        self.communication_delay = communication_delay
        #: The learned partner robot's policy (None: the admittance baseline flies it).
        self.partner = partner
        if partner is not None:
            check_partner(env_kind, partner)

    def for_env(self, env):
        """``observations -> actions`` for one episode of the parallel env `env` (a policy that sees
        an observation history starts the episode's with zeros, as ``VecFrameStack`` does).

        Raises:
            ValueError: the env's spaces do not match what the model was trained on.
        """
        core = env.unwrapped
        sizes = {a: core.observation_space(a).shape[0] for a in core.possible_agents}
        history = ObservationHistory(self.frame_stack) if self.frame_stack > 1 else None
        if self.communication_delay is not None:  # the model observes what the channel delivers
            channel = Channel(core.possible_agents, sizes, self.communication_delay)
            channel.start()
            total = sum(sizes.values())
            base = self._base_actor(env, history, {a: total for a in sizes})
            act = lambda observations: base(channel.extend(observations))  # noqa: E731
        else:
            act = self._base_actor(env, history, sizes)
        if not self.residual_agents:
            return act
        controller = AdmittancePolicy(env.unwrapped)
        scale, agents = self.residual_scale, residual_agents(self.env_kind, tuple(env.unwrapped.possible_agents))

        def residual_act(observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
            actions = act(observations)
            for agent in agents:  # the training composition, from the robot's own observation
                actions[agent] = residual_command(controller(agent, observations[agent]), actions[agent], scale)
            return actions
        return residual_act

    def robot_actor(self, env, agent: str) -> Callable[[np.ndarray], np.ndarray]:
        """``observation -> action`` of the one robot a per-robot learner flies, from that robot's own
        observation only, for one episode of `env` (a fresh observation history). A residual learner
        adds its correction to the robot's own admittance command, as in training. This is how a
        :mod:`team <cable_comanip_env.learning.team>` flies each robot with its own learner.

        Raises:
            ValueError: not a per-robot learner of `agent` (``slave-only`` flies only the slave), a
                learner trained with the communication channel, or an env of another layout.
        """
        core = self._check_robot(env, agent)
        history = ObservationHistory(self.frame_stack) if self.frame_stack > 1 else None
        if not self.residual_agents:
            return lambda observation: self._predict(np.asarray(observation)[None], history)[0]
        controller, scale = AdmittancePolicy(core), self.residual_scale
        return lambda observation: residual_command(
            controller(agent, observation), self._predict(np.asarray(observation)[None], history)[0], scale)

    def robot_actor_batch(self, env, agent: str) -> Callable[[np.ndarray], np.ndarray]:
        """``(n, obs_dim) -> (n, 3)``: :meth:`robot_actor` for the copies of a batched env at once
        (one network call; a partner in batched training). Only for a learner without an observation
        history (the copies' histories would be the batched env's to keep).

        Raises:
            ValueError: as :meth:`robot_actor`, or a learner with ``frame_stack`` > 1.
        """
        if self.frame_stack > 1:
            raise ValueError(f"a {self.env_kind} learner with frame_stack {self.frame_stack} cannot act for a batch")
        core = self._check_robot(env, agent)
        if not self.residual_agents:
            return lambda observations: self._predict(np.asarray(observations, dtype=np.float32))
        controller, scale = AdmittancePolicy(core).agents[agent], self.residual_scale
        return lambda observations: residual_command(
            controller.act_batch(observations), self._predict(np.asarray(observations, dtype=np.float32)), scale)

    def _check_robot(self, env, agent: str):
        """The checks of :meth:`robot_actor`; returns the env to read spaces from (a batched env has
        no wrapper stack to unwrap)."""
        if base_kind(self.env_kind) != f"{agent}-only":
            raise ValueError(f"a {self.env_kind} learner does not fly the {quote(agent, 20)} alone")
        if self.communication_delay is not None:
            raise ValueError(f"this {self.env_kind} learner was trained with the communication channel: "
                             f"it needs the other robot's observation")
        core = getattr(env, "unwrapped", env)
        self._check(self.model.observation_space.shape, core.observation_space(agent).shape)
        return core

    def _base_actor(self, env, history: Optional["ObservationHistory"], sizes: Mapping[str, int]):
        """The base learner's actor on observations of `sizes` (the channel's, when there is one)."""
        core = env.unwrapped
        expected = self.model.observation_space.shape
        kind = base_kind(self.env_kind)
        if kind == "centralized":
            self._check(expected, core.state_space.shape)
            return lambda observations: self._centralized(core, history)
        if kind in SLOT_KINDS:
            team = tuple(core.possible_agents)
            size = max(sizes[a] for a in team)
            # mappo: the critic's state entries, which the actor does not read, stay unknown (NaN)
            blind = core.state_space.shape[0] if kind in CRITIC_STATE_KINDS else 0
            self._check(expected, (size + ROLES + blind,))
            # one policy for every robot of its role: it flies a team of any size (a slave like a slave)
            return lambda observations: self._shared(observations, team, size, history, blind)
        learner = kind.split("-")[0]
        self._check(expected, (sizes[learner if learner in sizes else core.possible_agents[1]],))
        if self.partner is not None:  # the learned partner flies the other robot, from its own observation
            other = next(a for a in core.possible_agents if a != learner)
            partner_act = self.partner.robot_actor(env, other)
            return lambda observations: {other: partner_act(observations[other]),
                                         learner: self._predict(observations[learner][None], history)[0]}
        partner = AdmittancePolicy(core)
        # a slave-only model flies every slave of a larger team, each from its own observation
        flown = list(core.possible_agents[1:]) if learner == "slave" else [learner]

        def act(observations: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
            actions = self._predict(np.stack([observations[a] for a in flown]), history)
            return {**partner.act({a: o for a, o in observations.items() if a not in flown}),
                    **{agent: actions[i] for i, agent in enumerate(flown)}}
        return act

    # ------------------------------------------------------------------ internals
    def _predict(self, batch: np.ndarray, history: Optional["ObservationHistory"] = None) -> np.ndarray:
        if self.normalizer is not None:
            batch = self.normalizer.normalize_obs(batch)
        if history is not None:
            batch = history.push(batch)
        actions, _ = self.model.predict(batch.astype(np.float32), deterministic=True)
        return np.asarray(actions, dtype=np.float32)

    def _shared(self, observations: Mapping[str, np.ndarray], team: Sequence[str], size: int,
                history: Optional["ObservationHistory"], blind: int = 0) -> Dict[str, np.ndarray]:
        batch = np.stack([pad_and_tag(observations[a], i, size) for i, a in enumerate(team)])
        if blind:  # decentralized execution: no state; NaN, so that any use of it would show
            batch = np.concatenate([batch, np.full((len(team), blind), np.nan, np.float32)], axis=1)
        actions = self._predict(batch, history)
        return {agent: actions[i] for i, agent in enumerate(team)}

    def _centralized(self, core, history: Optional["ObservationHistory"]) -> Dict[str, np.ndarray]:
        space = core.state_space
        action = self._predict(np.clip(core.state(), space.low, space.high)[None], history)[0]
        return {agent: action[3 * i:3 * i + 3] for i, agent in enumerate(AGENTS)}

    def _check(self, expected, actual) -> None:
        if self.frame_stack > 1:
            actual = tuple(actual)[:-1] + (tuple(actual)[-1] * self.frame_stack,)
        if tuple(expected) != tuple(actual):
            raise ValueError(f"the {self.env_kind} model takes observations of shape {tuple(expected)}, "
                             f"but this env gives {tuple(actual)} (trained on another observation layout?)")


def check_partner(env_kind: str, partner: Any) -> None:
    """A per-robot learner's trained partner must be the other robot's per-robot learner, acting
    from its own observation alone (no communication channel).

    Raises:
        ValueError: the learner has no partner robot (``shared``, ``centralized``), or the partner
            is not the other robot's per-robot learner, was trained with the channel or with an
            observation history, or has a learned partner itself.
    """
    kind = base_kind(env_kind)
    if kind not in ("slave-only", "master-only"):
        raise ValueError(f"a {quote(env_kind, 30)} learner flies both robots: it has no partner")
    other = "master" if kind == "slave-only" else "slave"
    partner_kind = getattr(partner, "env_kind", None)
    if partner_kind is None or base_kind(partner_kind) != f"{other}-only":
        raise ValueError(f"the partner of a {env_kind} learner must be a {other}-only (or residual-{other}-only) "
                         f"run, not {quote(partner_kind, 30)}")
    if getattr(partner, "communication_delay", None) is not None:
        raise ValueError("the partner was trained with the communication channel: it needs the other observation")
    if getattr(partner, "frame_stack", 1) > 1:  # a training env would have to keep its history per episode
        raise ValueError("the partner sees an observation history (frame_stack > 1); give one without")
    if getattr(partner, "partner", None) is not None:
        raise ValueError("the partner was itself trained with a learned partner; give a run trained next to the "
                         "baseline (one level of partners keeps runs self-contained)")


class ObservationHistory:
    """The last `frames` observations of each row (robot) of a batch, oldest first, stacked along the
    last axis, zeros before an episode's first: SB3's ``StackedObservations``, the stack
    ``VecFrameStack`` hands a policy in training, kept for one episode."""

    def __init__(self, frames: int):
        self.frames = frames
        self._stacks: Optional[StackedObservations] = None

    def push(self, batch: np.ndarray) -> np.ndarray:
        """Add this step's (n, d) observations; return the (n, frames * d) stacks (a copy)."""
        if self._stacks is None:  # the episode's first observations
            space = spaces.Box(-np.inf, np.inf, batch.shape[-1:], np.float32)
            self._stacks = StackedObservations(len(batch), self.frames, space)
            return np.array(self._stacks.reset(batch))
        rows = len(batch)
        stacked, _ = self._stacks.update(batch, np.zeros(rows, bool), [{} for _ in range(rows)])
        return np.array(stacked)


@dataclass
class TrainedRun:
    """A run directory written by :func:`~cable_comanip_env.learning.train.train`, loaded.

    Attributes:
        path: the directory.
        env_kind: the learner (``slave-only``, ...).
        algo: ``ppo`` or ``sac``.
        settings: the run's ``train.yaml`` (seed, budget, scenario, overrides, hyperparameters).
        policy: the model as a :class:`LearnedPolicy`.
        run_format: ``"data"`` (loaded without unpickling) or ``"pickle"`` (an old-format run
            loaded with ``trust=True``).
    """

    path: Path
    env_kind: str
    algo: str
    settings: Dict[str, Any]
    policy: LearnedPolicy
    run_format: str = "data"

    @property
    def label(self) -> str:
        """``<algo> <learner>`` plus the directory name (``<run>/best`` for a validation-best policy,
        so that the best policies of two runs get two labels), for tables."""
        name = f"{self.path.parent.name}/best" if self.path.name == "best" and self.path.parent.name else self.path.name
        return f"{self.algo} {self.env_kind} ({name})"

    def policy_factory(self, env: Any) -> Callable[[Mapping[str, np.ndarray]], Dict[str, np.ndarray]]:
        """:data:`~cable_comanip_env.analysis.rollout.PolicyFactory` of this run."""
        return self.policy.for_env(env)


def old_format_message(path: Path) -> str:
    """Why an old-format run directory is refused, and the two ways on."""
    return (f"{path} is an old-format run directory ({' / '.join(PICKLE_FILES)} without {POLICY_FILE}): it can only be "
            f"loaded by unpickling, which can run arbitrary code. Pass trust=True (CLI: --trust) only for files you "
            f"trust; to convert a trusted run to the data-only format once: "
            f"python -m cable_comanip_env.learning.convert {path}")


def load_run(path: Union[str, Path], trust: bool = False, *, _as_partner: bool = False) -> TrainedRun:
    """Load a run directory, or its ``best/``, without unpickling anything.

    A data-only run (``policy.pt``, optional ``normalization.json``; see
    :mod:`~cable_comanip_env.learning.run_format`) is rebuilt from its ``train.yaml`` and
    ``config.yaml`` (``best/`` uses those of the run above it). An old-format run (``model.zip``,
    ``vecnormalize.pkl``) is loaded the old way, by unpickling, only with ``trust=True``.

    Every file is read through :func:`~cable_comanip_env.learning.run_format.run_file` (no
    symlink out of the run, regular files only) and the bounded readers of
    :mod:`cable_comanip_env.core.config`; ``metadata.json``, when there, is read and checked too
    (``load_run`` itself uses none of it, but ``compare`` does). A refused run changes nothing
    and runs nothing.

    Args:
        path: the run directory.
        trust: allow unpickling an old-format run (only for files you trust: a pickle can run
            any code when loaded).

    Raises:
        FileNotFoundError: not a run directory (no ``policy.pt``, no ``train.yaml``), or a file
            the run needs is missing.
        ValueError: an old-format run without ``trust=True`` (nothing was unpickled); invalid
            ``train.yaml``, ``metadata.json``, weights or statistics; a file that leaves the run
            directory or is not a regular file; a ``partner/`` that is a loop or has a partner
            itself (``ConfigError`` is a ``ValueError``).
    """
    path = Path(path)
    found = run_format(path)
    if found is None:
        raise FileNotFoundError(f"{path} is not a training run directory: {POLICY_FILE} is missing")
    if found == "pickle" and not trust:
        raise ValueError(old_format_message(path))
    settings_file = _run_file(path, "train.yaml")
    settings = read_yaml(settings_file)
    metadata_file = _find_run_file(path, "metadata.json")
    if metadata_file is not None:
        read_metadata(metadata_file)
    env_kind, algo = settings.get("env"), settings.get("algo")
    if env_kind not in ENV_KINDS:
        raise ConfigError(f"{settings_file}: unknown learner {quote(env_kind, 40)}; expected one of {list(ENV_KINDS)}")
    if algo not in ALGORITHMS:
        raise ConfigError(f"{settings_file}: unknown algo {quote(algo, 40)}; expected one of {list(ALGORITHMS)}")
    if found == "pickle":
        return _load_pickled_run(path, env_kind, algo, settings)
    try:
        hyperparams = entry_from_dict(algo, env_kind, settings.get("hyperparams"), source=str(settings_file))
    except ConfigError as error:
        raise ConfigError(f"{settings_file}: hyperparams: {error}") from None
    config = load_config(_run_file(path, "config.yaml"))
    observation_space, action_space = learner_spaces(env_kind, config, hyperparams.frame_stack,
                                                     hyperparams.communication_delay)
    spec = learner_policy(hyperparams, config) if base_kind(env_kind) in CRITIC_STATE_KINDS else None
    policy, stats = load_policy(path, hyperparams, observation_space, action_space, spec)
    partner = None
    if settings.get("partner") is not None:  # trained next to a learned partner, shipped inside the run
        if _as_partner:  # one level of partners (check_partner); refused before recursing into it
            raise ConfigError(f"{settings_file}: this run is a partner and has a partner itself (one level of "
                              "partners keeps runs self-contained)")
        partner_dir = _run_file(path, PARTNER_DIR, directory=True)
        partner = load_run(partner_dir, _as_partner=True).policy
    learned = LearnedPolicy(policy, env_kind, stats, hyperparams.residual_scale, hyperparams.frame_stack,
                            hyperparams.communication_delay, partner)
    return TrainedRun(path, env_kind, algo, settings, learned)


def _find_run_file(path: Path, name: str, *, directory: bool = False) -> Optional[Path]:
    """`name` in the run directory, or in the run above it for ``best/`` (which holds only weights),
    checked by :func:`~cable_comanip_env.learning.run_format.run_file`; None if in neither.

    Raises:
        ConfigError: refused by ``run_file`` (a symlink out of its directory, not a regular file).
    """
    for root in (path, path.parent):
        found = run_file(root, name, directory=directory)
        if found is not None:
            return found
    return None


def _run_file(path: Path, name: str, *, directory: bool = False) -> Path:
    """:func:`_find_run_file`, required.

    Raises:
        FileNotFoundError: in neither. ConfigError: refused by ``run_file``.
    """
    found = _find_run_file(path, name, directory=directory)
    if found is None:
        raise FileNotFoundError(f"{path} is not a training run directory: {name} is missing")
    return found


def _load_pickled_run(path: Path, env_kind: str, algo: str, settings: Dict[str, Any]) -> TrainedRun:
    """The old way: SB3's ``load`` (cloudpickled entries) and the pickled ``VecNormalize``. Trusted files only.

    The ``VecNormalize``'s statistics act as
    :class:`~cable_comanip_env.learning.normalization.NormalizationStats` (its floor, or the default
    one for a plain ``VecNormalize``): the one normalisation of a loaded run."""
    model = algorithm_class(algo).load(path / "model.zip", device="cpu")
    normalizer = None
    if (path / "vecnormalize.pkl").is_file():
        with open(path / "vecnormalize.pkl", "rb") as handle:
            pickled = pickle.load(handle)  # noqa: S301 - only with trust=True, see load_run
        if not isinstance(pickled, VecNormalize):
            raise ValueError(f"{path / 'vecnormalize.pkl'} holds a {type(pickled).__name__}, not a VecNormalize")
        normalizer = NormalizationStats.from_vec_normalize(pickled)
    return TrainedRun(path, env_kind, algo, settings, LearnedPolicy(model, env_kind, normalizer), run_format="pickle")

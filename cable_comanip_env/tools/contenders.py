"""What a comparison compares: the contenders, their flags and the training runs behind them.

A :class:`Contender` is a label and a policy factory (:func:`baseline_contender`,
:func:`learned_contender`, :func:`team_contender` build the usual ones). Every contender carries
:class:`ContenderFlags` (``communication_less``, ``uses_baseline``, ``partner_baseline``), the
baseline's by construction (:data:`BASELINE_FLAGS`), a learned run's from its learner kind
(:data:`LEARNER_FLAGS`, one row per kind). A learned contender also carries its :class:`RunInfo`
(:func:`run_info`): runs whose training settings agree on everything but the seed are one learner
trained several times (grouped by :mod:`cable_comanip_env.tools.grouping`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Union

from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.core.config import read_json
from cable_comanip_env.analysis.rollout import Policy, admittance_policy_factory
from cable_comanip_env.tools.formatting import short

__all__ = ["BASELINE_FLAGS", "BASELINE_LABEL", "BASELINE_ROLES", "LEARNER_FLAGS", "Contender", "ContenderFlags",
           "RunInfo", "baseline_contender", "learned_contender", "learner_flags", "run_info", "team_contender"]

#: The baseline's label in tables, plots and JSON.
BASELINE_LABEL = "admittance"


# ---------------------------------------------------------------------------- flags
#: How the admittance controller enters a contender's actions (:attr:`ContenderFlags.baseline_role`).
BASELINE_ROLES = ("self", "partner", "residual", "none")


@dataclass(frozen=True)
class ContenderFlags:
    """What a contender needs at execution time.

    Attributes:
        communication_less: True when, at execution, each robot's action depends only on its own
            observation (its own measurements and pre-mission commands): no robot reads the
            other's state or the load's. A robot running the admittance baseline is local too.
        baseline_role: how the admittance controller's command enters the actions: ``self`` (the
            contender is the baseline), ``partner`` (one robot runs the unmodified baseline, the
            other is learned: slave-only / master-only), ``residual`` (a learned correction is
            added to the baseline's command) or ``none`` (the actions are the learned policy's).
    """

    communication_less: bool
    baseline_role: str

    def __post_init__(self) -> None:
        if self.baseline_role not in BASELINE_ROLES:
            raise ValueError(f"baseline_role {short(self.baseline_role)}: expected one of {list(BASELINE_ROLES)}")

    @property
    def uses_baseline(self) -> bool:
        """True when the actions include the admittance controller's command (any role but ``none``)."""
        return self.baseline_role != "none"

    @property
    def partner_baseline(self) -> bool:
        """True when one robot runs the unmodified baseline (role ``partner``)."""
        return self.baseline_role == "partner"

    def to_dict(self) -> Dict[str, Any]:
        """The three flags and the role (JSON)."""
        return {"communication_less": self.communication_less, "uses_baseline": self.uses_baseline,
                "partner_baseline": self.partner_baseline, "baseline_role": self.baseline_role}


#: The admittance baseline: local by construction (eq. 3 uses each robot's own measurements).
BASELINE_FLAGS = ContenderFlags(communication_less=True, baseline_role="self")
#: Learner kind (``train.yaml``'s ``env``) -> its flags. A new kind adds one row (a residual
#: learner: ``ContenderFlags(True, "residual")``; a learner with communication: ``False``);
#: tests check that every kind of :data:`~cable_comanip_env.learning.hyperparams.ENV_KINDS` has one.
LEARNER_FLAGS: Dict[str, ContenderFlags] = {
    "slave-only": ContenderFlags(communication_less=True, baseline_role="partner"),
    "master-only": ContenderFlags(communication_less=True, baseline_role="partner"),
    # one set of weights, but each robot acts from its own padded, id-tagged observation
    "shared": ContenderFlags(communication_less=True, baseline_role="none"),
    # the shared actor (own observation only); its critic read state() in training only
    "mappo": ContenderFlags(communication_less=True, baseline_role="none"),
    # reads the env's full state(): the oracle with communication
    "centralized": ContenderFlags(communication_less=False, baseline_role="none"),
    # each robot's correction to its own admittance command, from its own observation
    "residual-shared": ContenderFlags(communication_less=True, baseline_role="residual"),
    "residual-slave-only": ContenderFlags(communication_less=True, baseline_role="residual"),
    "residual-master-only": ContenderFlags(communication_less=True, baseline_role="residual"),
    "residual-mappo": ContenderFlags(communication_less=True, baseline_role="residual"),
}


def learner_flags(learner: str) -> ContenderFlags:
    """The flags of a learner kind (:data:`LEARNER_FLAGS`).

    Raises:
        ValueError: a kind without a row.
    """
    try:
        return LEARNER_FLAGS[learner]
    except (KeyError, TypeError):
        raise ValueError(f"learner {short(learner)} has no row in LEARNER_FLAGS (known: {sorted(LEARNER_FLAGS)}); "
                         f"add one saying whether it is communication-less and how it uses the baseline") from None



# ---------------------------------------------------------------------------- run metadata
#: Keys of ``train.yaml`` that do not make two runs different learners (the seed is what
#: differs between the runs of one learner; the hyperparameter file's path is machine-specific,
#: its content is in ``hyperparams``).
_NOT_THE_LEARNER = ("seed", "hyperparams_file")


@dataclass(frozen=True)
class RunInfo:
    """Where a learned contender comes from, for grouping runs across training seeds.

    Attributes:
        learner: the learner kind (``slave-only``, ...).
        algo: the algorithm (``ppo``, ...).
        training_seed: the run's training seed (None if unknown).
        group_key: the run's training settings without the seed, as canonical JSON, and which
            policy of the run (``final`` or ``best``): runs with equal keys are one learner trained
            with different seeds.
        checkpoint: ``final`` (the run directory) or ``best`` (its ``best/``).
    """

    learner: str
    algo: str
    training_seed: Optional[int]
    group_key: str
    checkpoint: str = "final"

    @property
    def name(self) -> str:
        """``<algo> <learner>``, plus `` (best)`` for a validation-best policy."""
        return f"{self.algo} {self.learner}" + (" (best)" if self.checkpoint == "best" else "")

    def to_dict(self) -> Dict[str, Any]:
        """Learner, algorithm, training seed and checkpoint (JSON; the group key is left out)."""
        return {"learner": self.learner, "algo": self.algo, "training_seed": self.training_seed,
                "checkpoint": self.checkpoint}


def run_info(settings: Mapping[str, Any], path: Union[str, Path, None] = None) -> Optional[RunInfo]:
    """The :class:`RunInfo` of a run from its ``train.yaml`` settings; None without a learner and an algo.

    Args:
        settings: the run's ``train.yaml`` (``env``, ``algo``, ``seed``, budget, scenario,
            overrides, hyperparameters).
        path: the run directory; a ``best/`` directory (one whose parent holds ``train.yaml``),
            or a copy of one (its ``metadata.json`` says ``checkpoint: {name: best}``, as
            :func:`~cable_comanip_env.learning.run_format.copy_run` writes), is the ``best`` checkpoint.
    """
    learner, algo = settings.get("env"), settings.get("algo")
    if not isinstance(learner, str) or not isinstance(algo, str):
        return None
    seed = settings.get("seed")
    checkpoint = "final"
    if path is not None:
        folder = Path(path)
        if folder.name == "best" and (folder.parent / "train.yaml").is_file():
            checkpoint = "best"
        elif _copied_checkpoint(folder) == "best":
            checkpoint = "best"
    identity = {k: v for k, v in settings.items() if k not in _NOT_THE_LEARNER}
    if isinstance(identity.get("partner"), dict):  # which partner learner, not which of its seeds or paths
        identity["partner"] = {k: identity["partner"].get(k) for k in ("learner", "checkpoint")}
    key = json.dumps({"settings": jsonable(identity), "checkpoint": checkpoint}, sort_keys=True)
    return RunInfo(learner, algo, int(seed) if isinstance(seed, int) else None, key, checkpoint)


def _copied_checkpoint(folder: Path) -> Optional[str]:
    """The ``checkpoint.name`` a copied run's ``metadata.json`` records, if any (None when unreadable)."""
    try:
        block = read_json(folder / "metadata.json").get("checkpoint")
    except (OSError, ValueError, AttributeError):  # a ConfigError is a ValueError
        return None
    name = block.get("name") if isinstance(block, dict) else None
    return name if name in ("best", "final") else None


# ---------------------------------------------------------------------------- contenders
@dataclass
class Contender:
    """One policy to compare.

    Attributes:
        label: its name in tables, plots and JSON; unique within a comparison.
        policy_factory: ``env -> policy`` with ``policy(observations) -> actions`` on the
            parallel env's per-agent dicts (as :data:`cable_comanip_env.analysis.rollout.PolicyFactory`);
            called once per episode, so stateful policies start fresh. The env is the plain
            :class:`~cable_comanip_env.CableComanipEnv`: a policy trained on a wrapped env
            (another observation view, say) must apply that transformation itself.
        source: where the policy comes from ("admittance baseline", a model directory), for
            the table's legend and the JSON.
        flags: what it needs at execution (:class:`ContenderFlags`); None: unknown.
        run: the training run behind a learned policy (:class:`RunInfo`), used to group runs
            across training seeds; None: not a training run (never grouped).
    """

    label: str
    policy_factory: Callable[[Any], Policy]
    source: str = ""
    flags: Optional[ContenderFlags] = None
    run: Optional[RunInfo] = None


def baseline_contender(label: str = BASELINE_LABEL) -> Contender:
    """The paper's master-slave admittance controller (``baselines.AdmittancePolicy``)."""
    return Contender(label, admittance_policy_factory, "admittance baseline (Tognon et al., RA-L 2018, eq. 3)",
                     flags=BASELINE_FLAGS)


def learned_contender(run: Any, label: Optional[str] = None) -> Contender:
    """A loaded training run as a contender, with its flags and :class:`RunInfo`.

    Args:
        run: a :class:`~cable_comanip_env.learning.policies.TrainedRun` (anything with ``label``,
            ``path``, ``settings`` and ``policy_factory``).
        label: the table label (default: the run's).

    Raises:
        ValueError: the run's learner kind has no row in :data:`LEARNER_FLAGS`.
    """
    info = run_info(run.settings, run.path)
    flags = learner_flags(info.learner) if info is not None else None
    hyperparams = run.settings.get("hyperparams") if isinstance(run.settings, dict) else None
    if flags is not None and isinstance(hyperparams, dict) and hyperparams.get("communication_delay") is not None:
        flags = replace(flags, communication_less=False)  # trained with the opt-in channel
    partner = run.settings.get("partner") if isinstance(run.settings, dict) else None
    if info is not None and flags is not None and isinstance(partner, dict):  # a learned partner, not the baseline
        residual = any(str(kind).startswith("residual-") for kind in (info.learner, partner.get("learner")))
        flags = replace(flags, baseline_role="residual" if residual else "none")
    return Contender(run.label if label is None else label, run.policy_factory, source=str(run.path), flags=flags,
                     run=info)


def team_contender(team: Any, label: Optional[str] = None) -> Contender:
    """A loaded team of per-robot learners (:mod:`cable_comanip_env.learning.team`) as a contender.

    Each robot acts with its own member's policy from its own observation: communication-less,
    with no baseline inside unless a member is residual. Teams whose members have equal training
    settings (but for the seed) and checkpoints group across seeds like the runs of one learner.

    Args:
        team: a :class:`~cable_comanip_env.learning.team.TrainedTeam` (anything with ``label``,
            ``path``, ``members``, ``settings``, ``algo``, ``uses_baseline`` and ``policy_factory``).
        label: the table label (default: the team's).
    """
    sources = team.settings.get("sources")
    sources = sources if isinstance(sources, dict) else {}
    identity, seeds = {}, set()
    for agent, run in sorted(team.members.items()):
        identity[agent] = {k: v for k, v in run.settings.items() if k not in _NOT_THE_LEARNER}
        seeds.add(run.settings.get("seed"))
        source = sources.get(agent)
        identity[agent]["checkpoint"] = source.get("checkpoint", "final") if isinstance(source, dict) else "final"
    seed = seeds.pop() if len(seeds) == 1 else None
    key = json.dumps({"team": jsonable(identity)}, sort_keys=True)
    info = RunInfo("team", team.algo, seed if isinstance(seed, int) else None, key)
    flags = ContenderFlags(communication_less=True, baseline_role="residual" if team.uses_baseline else "none")
    return Contender(team.label if label is None else label, team.policy_factory, source=str(team.path), flags=flags,
                     run=info)


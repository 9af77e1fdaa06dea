"""Compare the admittance baseline and learned policies on the same scenario and held-out starts.

The harness behind ``cable-comanip compare``: :func:`compare` evaluates every
:class:`Contender` (a label and a policy factory, see :func:`baseline_contender`) on one
scenario and one list of reset seeds and returns a :class:`Comparison`;
:func:`format_comparison` prints it as one aligned table (one row per contender, the runs of
one learner as one row of a second table, see below),
:func:`format_comparison_markdown` as a Markdown table, :func:`comparison_to_dict` as JSON-able
data and :func:`plot_comparison` draws the error curves.

Seed contract (held-out initial states, :mod:`cable_comanip_env.analysis.seeds`): the env draws
its initial state from its own generator, seeded by ``reset(seed=...)``, so the same seed gives
every contender the same start. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED`
(10 000); the default evaluation seeds :data:`HELD_OUT_SEEDS` (10 000 ... 10 019) are therefore
starts no learned policy has been trained on. Evaluating on other seeds is allowed, but the
header then says that the seeds are not held out.

Flags: every contender carries :class:`ContenderFlags` (``communication_less``,
``uses_baseline``, ``partner_baseline``), the baseline's by construction, a learned run's from its
learner kind (:data:`LEARNER_FLAGS`, one row per kind).

Training seeds: learned runs whose training settings agree on everything but the seed
(:func:`run_info`) are one learner trained several times. :func:`compare` groups them
(:class:`ContenderGroup`): for each metric of :data:`SEED_METRICS`, the mean over the runs and a
95 % Student-t interval (:func:`seed_interval`); the per-run results stay in the comparison.

Torch: :func:`compare` runs with torch limited to one thread (:func:`torch_threads`), as
training does; two threads on a loaded 2-core machine made a comparison 4-5 times slower.

Units: SI (m, s, N); angles are radians in every field and JSON value, degrees only in
printed tables and plots (columns say so).

    >>> from cable_comanip_env.tools.compare import Contender, baseline_contender, compare, format_comparison
    >>> still = Contender("hold still", lambda env: (lambda obs: {a: [0.0, 0.0, 0.0] for a in obs}))
    >>> result = compare([baseline_contender(), still], seeds=range(10_000, 10_002), progress=False,
    ...                  task__time_limit=2.0)
    >>> print(format_comparison(result))  # doctest: +SKIP
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
import textwrap
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

from scipy import special  # stdtrit; scipy.stats would add ~1.5 s to every CLI start

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.jsonable import json_float, jsonable
from cable_comanip_env.analysis.metrics import Summary, summarize
from cable_comanip_env.analysis.rollout import Policy, admittance_policy_factory, rollouts
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS, all_held_out
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.formatting import align, fmt, fmt_deg, force_text, seeds_text, short
from cable_comanip_env.tools.plots import plot_comparison
from cable_comanip_env.tools.progress import EpisodeProgress

__all__ = ["BASELINE_FLAGS", "BASELINE_LABEL", "BASELINE_ROLES", "CONFIDENCE", "FIRST_HELD_OUT_SEED",
           "HELD_OUT_SEEDS", "LEARNER_FLAGS", "SEED_METRICS", "Comparison", "Contender", "ContenderFlags",
           "ContenderGroup", "ContenderResult", "ContenderSummary", "RunInfo", "SeedInterval", "baseline_contender",
           "compare", "comparison_to_dict", "format_comparison", "format_comparison_header",
           "format_comparison_markdown", "format_groups", "group_contenders", "learned_contender", "learner_flags",
           "plot_comparison", "run_info", "seed_interval", "seeds_text", "summarize_contender", "t_quantile",
           "team_contender", "torch_threads"]

BASELINE_LABEL = "admittance"
#: Confidence level of the intervals across training seeds.
CONFIDENCE = 0.95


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


def _flags_text(flags: Optional[ContenderFlags]) -> str:
    if flags is None:
        return "flags unknown"
    local = "communication-less" if flags.communication_less else "with communication"
    role = {"self": "is the baseline", "partner": "baseline partner robot", "residual": "residual on the baseline",
            "none": "no baseline"}[flags.baseline_role]
    return f"{local}, {role}"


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
        block = json.loads((folder / "metadata.json").read_text()).get("checkpoint")
    except (OSError, ValueError, AttributeError):
        return None
    name = block.get("name") if isinstance(block, dict) else None
    return name if name in ("best", "final") else None


# ---------------------------------------------------------------------------- data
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


#: A contender's aggregate (the one :class:`~cable_comanip_env.analysis.metrics.Summary`).
ContenderSummary = Summary
#: :func:`cable_comanip_env.analysis.metrics.summarize` under its old name.
summarize_contender = summarize


@dataclass
class ContenderResult:
    """One contender's episodes.

    Attributes:
        label, source, flags, run: from its :class:`Contender`.
        episodes: one result per seed, in seed order.
    """

    label: str
    source: str
    episodes: List[EpisodeResult]
    flags: Optional[ContenderFlags] = None
    run: Optional[RunInfo] = None

    def summary(self) -> Summary:
        """Aggregate over the episodes (see :class:`~cable_comanip_env.analysis.metrics.Summary`)."""
        return summarize(self.episodes)

    def to_dict(self, include_episodes: bool = True, include_traces: bool = False) -> Dict[str, Any]:
        """JSON-able: label, source, the flags (null when unknown), the run, summary and (if asked)
        the episodes, with their traces if asked."""
        flags = self.flags.to_dict() if self.flags is not None else dict.fromkeys(
            ("communication_less", "uses_baseline", "partner_baseline", "baseline_role"))
        out: Dict[str, Any] = {"label": self.label, "source": self.source, **flags,
                               "run": self.run.to_dict() if self.run is not None else None,
                               "summary": self.summary().to_dict()}
        if include_episodes:
            out["episodes"] = [e.to_dict(include_trace=include_traces) for e in self.episodes]
        return out


# ---------------------------------------------------------------------------- across training seeds
#: The per-run metrics averaged over the runs of one learner, each with the range it lives in
#: (intervals are clipped to it): success rate [-], median final position error [m], median
#: final attitude error [rad], median convergence time [s] (of the runs that converged at all).
SEED_METRICS: Tuple[Tuple[str, float, float], ...] = (
    ("success_rate", 0.0, 1.0),
    ("median_final_position_error", 0.0, math.inf),
    ("median_final_attitude_error", 0.0, math.pi),
    ("median_convergence_time", 0.0, math.inf),
)


def t_quantile(probability: float, df: int) -> float:
    """The `probability` quantile of Student's t distribution with `df` degrees of freedom.

    ``t_quantile(0.975, n - 1)`` is the factor of a two-sided 95 % interval over n runs
    (12.706 for 2 runs, 4.303 for 3, 2.776 for 5, 2.045 for 30).

    Raises:
        ValueError: `probability` outside (0, 1) or `df` < 1.
    """
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability {probability!r} must be in (0, 1)")
    if isinstance(df, bool) or not isinstance(df, int) or df < 1:
        raise ValueError(f"degrees of freedom {df!r} must be an integer >= 1")
    return float(special.stdtrit(df, probability))


@dataclass(frozen=True)
class SeedInterval:
    """A metric across the runs of one learner (one value per training seed).

    Attributes:
        mean: mean of the runs' values (NaN if no run has a finite value).
        low, high: the two-sided Student-t interval ``mean -+ t_{(1+c)/2, n-1} s / sqrt(n)``
            (s the sample standard deviation, ddof=1) at confidence c, clipped to the metric's
            range; NaN for fewer than two values.
        std: sample standard deviation (ddof=1; NaN for fewer than two values).
        n: runs with a finite value (the others, e.g. a run that never converged, are left out).
        confidence: c.
        values: the runs' values in run order (non-finite ones as NaN).
    """

    mean: float
    low: float
    high: float
    std: float
    n: int
    confidence: float
    values: Tuple[float, ...]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able (NaN as null)."""
        return {"mean": json_float(self.mean), "low": json_float(self.low), "high": json_float(self.high),
                "std": json_float(self.std), "n": self.n, "confidence": self.confidence,
                "values": [json_float(v) for v in self.values]}


def seed_interval(values: Iterable[Optional[float]], confidence: float = CONFIDENCE, low: float = -math.inf,
                  high: float = math.inf) -> SeedInterval:
    """Mean and Student-t interval of one metric over runs (see :class:`SeedInterval`).

    Args:
        values: one value per run; None and non-finite values are left out of the statistics.
        confidence: two-sided confidence level in (0, 1).
        low, high: the metric's range; the interval is clipped to it.

    Raises:
        ValueError: `confidence` outside (0, 1).
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r} must be in (0, 1), e.g. 0.95")
    every = tuple(math.nan if v is None else float(v) for v in values)
    finite = [v for v in every if math.isfinite(v)]
    n = len(finite)
    mean = math.fsum(finite) / n if n else math.nan
    if n < 2:
        return SeedInterval(mean, math.nan, math.nan, math.nan, n, confidence, every)
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in finite) / (n - 1))
    half = t_quantile(0.5 + confidence / 2.0, n - 1) * std / math.sqrt(n)
    return SeedInterval(mean, max(low, mean - half), min(high, mean + half), std, n, confidence, every)


@dataclass
class ContenderGroup:
    """The runs of one learner (equal :attr:`RunInfo.group_key`, different training seeds).

    Attributes:
        label: the group's row label (``ppo slave-only``; disambiguated if two groups share it).
        members: the runs' results, in contender order.
        confidence: confidence level of :meth:`statistics`.
    """

    label: str
    members: List[ContenderResult]
    confidence: float = CONFIDENCE

    @property
    def run(self) -> RunInfo:
        """The first member's :class:`RunInfo` (learner, algo, checkpoint are the group's)."""
        info = self.members[0].run
        assert info is not None  # groups hold training runs only
        return info

    @property
    def flags(self) -> Optional[ContenderFlags]:
        """The members' flags (one learner kind, so the same for all)."""
        return self.members[0].flags

    @property
    def training_seeds(self) -> List[Optional[int]]:
        """The members' training seeds, in contender order."""
        return [m.run.training_seed if m.run is not None else None for m in self.members]

    def statistics(self) -> Dict[str, SeedInterval]:
        """Metric name (:data:`SEED_METRICS`) -> its :class:`SeedInterval` over the members."""
        summaries = [m.summary() for m in self.members]
        return {name: seed_interval([getattr(s, name) for s in summaries], self.confidence, low, high)
                for name, low, high in SEED_METRICS}

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able: label, run info, flags, the members' labels and seeds, the statistics."""
        flags = self.flags.to_dict() if self.flags is not None else {}
        return {"label": self.label, "learner": self.run.learner, "algo": self.run.algo,
                "checkpoint": self.run.checkpoint, **flags, "runs": len(self.members),
                "members": [m.label for m in self.members], "training_seeds": self.training_seeds,
                "statistics": {name: interval.to_dict() for name, interval in self.statistics().items()}}


def group_contenders(contenders: Sequence[Union[Contender, ContenderResult]]) -> List[List[int]]:
    """Indices of the contenders that are runs of one learner, one list per learner with >= 2 runs.

    Two contenders are runs of one learner when both have a :class:`RunInfo` with equal
    ``group_key`` (training settings equal but for the seed, same checkpoint). Groups come in
    the order of their first member; a run alone is no group.

    Raises:
        ValueError: two runs of one learner with the same training seed (the same directory
            twice, or a copy): a seed interval needs independent runs.
    """
    by_key: Dict[str, List[int]] = {}
    for index, contender in enumerate(contenders):
        if contender.run is not None:
            by_key.setdefault(contender.run.group_key, []).append(index)
    groups = [indices for indices in by_key.values() if len(indices) > 1]
    for indices in groups:
        seen: Dict[Optional[int], str] = {}
        for index in indices:
            info, label = contenders[index].run, contenders[index].label
            assert info is not None
            if info.training_seed in seen:
                raise ValueError(f"{short(seen[info.training_seed])} and {short(label)} are runs of {info.name} with "
                                 f"the same training seed {info.training_seed}: the interval across seeds needs "
                                 f"independent runs (give each run once, or do not group: --no-group)")
            seen[info.training_seed] = label
    return groups


def _group_labels(groups: Sequence[List[ContenderResult]]) -> List[str]:
    """``<algo> <learner>`` per group, with the first member's label added where two groups share one."""
    names = [members[0].run.name if members[0].run is not None else members[0].label for members in groups]
    counts = Counter(names)
    return [name if counts[name] == 1 else f"{name} [{members[0].label}]" for name, members in zip(names, groups)]


@dataclass
class Comparison:
    """Every contender evaluated on one scenario and one list of seeds.

    Attributes:
        scenario: scenario name or YAML path.
        overrides: config overrides applied on top of it (env keyword form).
        seeds: the reset seeds, the same for every contender (so the same initial states).
        internal_force: t_L of the env config [N].
        position_tolerance: success tolerance on the position error [m].
        attitude_tolerance: success tolerance on the attitude error [rad].
        time_limit: episode length [s].
        contenders: one :class:`ContenderResult` per contender, in the given order (every run,
            grouped or not).
        groups: the runs of one learner across training seeds (:func:`group_contenders`); empty
            when not grouped.
    """

    scenario: str
    overrides: Dict[str, Any]
    seeds: List[int]
    internal_force: float
    position_tolerance: float
    attitude_tolerance: float
    time_limit: float
    contenders: List[ContenderResult] = field(default_factory=list)
    groups: List[ContenderGroup] = field(default_factory=list)

    @property
    def ungrouped(self) -> List[ContenderResult]:
        """The contenders that are in no group, in order."""
        grouped = {id(m) for g in self.groups for m in g.members}
        return [c for c in self.contenders if id(c) not in grouped]

    @property
    def held_out(self) -> bool:
        """True if every seed is in the held-out range (>= :data:`FIRST_HELD_OUT_SEED`)."""
        return all_held_out(self.seeds)

    @property
    def labels(self) -> List[str]:
        """The contenders' labels, in order."""
        return [c.label for c in self.contenders]

    @property
    def results(self) -> Dict[str, List[EpisodeResult]]:
        """Label -> that contender's episodes (in seed order)."""
        return {c.label: c.episodes for c in self.contenders}

    def summaries(self) -> Dict[str, Summary]:
        """Label -> :class:`ContenderSummary`, in contender order."""
        return {c.label: c.summary() for c in self.contenders}


# ---------------------------------------------------------------------------- running
def compare(contenders: Sequence[Contender], scenario: Union[str, Path, Any] = "paper_regulation",
            seeds: Iterable[int] = HELD_OUT_SEEDS, progress: bool = True, group: bool = True,
            torch_threads: Optional[int] = 1, confidence: float = CONFIDENCE, **overrides: Any) -> Comparison:
    """Evaluate every contender on `scenario` for every seed.

    One env is built per contender from (scenario, overrides), all of them before the first
    episode runs, so a bad scenario or override fails at once. Each episode is
    ``rollout(env, contender.policy_factory(env), seed)`` (:mod:`cable_comanip_env.analysis.rollout`);
    as the env reseeds its generator on ``reset(seed=...)``, a seed gives every contender the
    same initial state.

    Args:
        contenders: the policies, e.g. ``[baseline_contender(), learned_contender(load_run(path))]``.
        scenario: shipped scenario name, YAML path or an :class:`~cable_comanip_env.core.params.EnvConfig`.
        seeds: reset seeds (default :data:`HELD_OUT_SEEDS`); non-negative, no duplicates.
        progress: show a tqdm progress bar on stderr (silently none if tqdm is missing).
        group: group the runs of one learner across training seeds (:func:`group_contenders`).
        torch_threads: torch's intra-op threads during the comparison (restored afterwards; see
            :func:`torch_threads`); None leaves torch alone.
        confidence: confidence level of the intervals across training seeds.
        **overrides: config overrides in the env's keyword form (``task__time_limit=5.0``,
            ``internal_force=0.7``).

    Returns:
        The :class:`Comparison`.

    Raises:
        ValueError: no contender, duplicate or empty labels, no seed, a negative or repeated seed,
            two runs of one learner with the same training seed, a bad thread count or confidence.
        ConfigError: unknown scenario or bad override (a ValueError).
    """
    contenders = list(contenders)
    seed_list = [int(s) for s in seeds]
    _check_contenders(contenders)
    _check_seeds(seed_list)
    _check_threads(torch_threads)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence {confidence!r} must be in (0, 1), e.g. 0.95")
    group_indices = group_contenders(contenders) if group else []
    envs: List[CableComanipEnv] = []
    try:
        for _ in contenders:
            envs.append(CableComanipEnv(scenario, **overrides))
        config = envs[0].config
        comparison = Comparison(
            scenario=scenario if isinstance(scenario, str) else _scenario_name(scenario), overrides=dict(overrides),
            seeds=seed_list, internal_force=config.task.internal_force,
            position_tolerance=config.task.success_position_tolerance,
            attitude_tolerance=config.task.success_attitude_tolerance, time_limit=config.task.time_limit)
        bar = EpisodeProgress(len(contenders) * len(seed_list), progress, "compare")
        try:
            with _limited_torch(torch_threads):
                for contender, env in zip(contenders, envs):
                    def count(result: EpisodeResult, label: str = contender.label) -> None:
                        bar.done(f"{label} seed={result.label}")

                    episodes = rollouts(env, contender.policy_factory, seed_list, on_episode=count)
                    comparison.contenders.append(ContenderResult(contender.label, contender.source, episodes,
                                                                 contender.flags, contender.run))
        finally:
            bar.close()
    finally:
        for env in envs:
            env.close()
    members = [[comparison.contenders[i] for i in indices] for indices in group_indices]
    comparison.groups = [ContenderGroup(label, group_members, confidence)
                         for label, group_members in zip(_group_labels(members), members)]
    return comparison


def _scenario_name(scenario: Any) -> str:
    """A scenario given as a path or a config, for the header (a config is not printed whole)."""
    return str(scenario) if isinstance(scenario, Path) else "(config object)"


# ---------------------------------------------------------------------------- torch threads
def _check_threads(threads: Optional[int]) -> None:
    if threads is None:
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"torch_threads {short(threads)} must be an integer >= 1 (or None to leave torch alone)")


@contextmanager
def torch_threads(threads: Optional[int]) -> Iterator[None]:
    """Limit torch's intra-op threads to `threads` inside the block, then restore them.

    The comparison's (and training's) networks are tiny, batch-of-one MLPs: extra threads only
    add synchronisation, and on a loaded machine they compete with the physics (a comparison
    took 5 min 23 s with two threads against 69 s with one). Set this before any model is loaded.
    Does nothing if torch is not installed, or for ``threads=None``.

    Raises:
        ValueError: `threads` is not an integer >= 1 (nor None).
    """
    _check_threads(threads)
    if threads is None or ("torch" not in sys.modules and importlib.util.find_spec("torch") is None):
        yield
        return
    import torch  # optional dependency (the train extra): only when installed

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


@contextmanager
def _limited_torch(threads: Optional[int]) -> Iterator[None]:
    """:func:`torch_threads` if torch is already imported (a loaded model imported it), else nothing:
    a comparison of torch-free policies does not pay for importing torch."""
    if threads is not None and "torch" in sys.modules:
        with torch_threads(threads):
            yield
    else:
        yield


def _check_contenders(contenders: Sequence[Contender]) -> None:
    if not contenders:
        raise ValueError("contenders is empty: compare needs at least one policy")
    seen = set()
    for contender in contenders:
        label = contender.label
        if not isinstance(label, str):
            raise ValueError(f"contender label of type {type(label).__name__}: expected a non-empty string")
        if not label.strip():
            raise ValueError(f"contender label {short(label)}: expected a non-empty string")
        if label in seen:
            raise ValueError(f"duplicate contender label {short(label)}: labels name the table rows and must be unique")
        seen.add(label)
        if not callable(contender.policy_factory):
            raise ValueError(f"contender {short(label)}: policy_factory is not callable")


def _check_seeds(seeds: Sequence[int]) -> None:
    if not seeds:
        raise ValueError("seeds is empty")
    negative = [s for s in seeds if s < 0]
    if negative:
        raise ValueError(f"seeds must be >= 0, got {negative[0]}")
    repeated = sorted(s for s, n in Counter(seeds).items() if n > 1)
    if repeated:
        raise ValueError(f"seed {repeated[0]} is given more than once (it would count twice)")


# ---------------------------------------------------------------------------- presentation
_COLUMNS = ("contender", "success", "pos med [m]", "pos p90 [m]", "att med [deg]", "att p90 [deg]",
            "conv time [s]", "peak T [N]", "effort", "return", "terminated")
_LEGEND = ("success: episodes successful at the end; pos/att: final load position and attitude errors, median "
           "and 90th percentile over the episodes; conv time: median over the converged episodes (their number "
           "in brackets); peak T: largest cable tension of any episode; effort: |a|² of the clipped normalised "
           "action, mean over robots and steps (then episodes); return: mean ± std over the episodes (an episode "
           "ended early sums fewer negative rewards: compare returns with the terminations in mind); terminated: "
           "episodes ended early, by reason")


def _row(result: ContenderResult) -> List[str]:
    s = result.summary()
    conv = "-" if s.median_convergence_time is None else f"{s.median_convergence_time:.2f}"
    terminated = ", ".join(f"{n} {reason}" for reason, n in s.terminations.items()) or "-"
    return [
        result.label, f"{s.successes}/{s.episodes}",
        fmt(s.median_final_position_error, "{:.4f}"), fmt(s.p90_final_position_error, "{:.4f}"),
        fmt_deg(s.median_final_attitude_error), fmt_deg(s.p90_final_attitude_error),
        f"{conv} ({s.converged}/{s.episodes})", fmt(s.max_peak_tension, "{:.2f}"),
        fmt(s.mean_control_effort, "{:.2e}"),
        f"{fmt(s.mean_return, '{:.2f}')} ± {fmt(s.std_return, '{:.2f}')}", terminated,
    ]


def format_comparison_header(comparison: Comparison, markdown: bool = False) -> str:
    """One line: scenario, t_L, seeds, time limit and success tolerances (and the overrides).

    With ``markdown`` the overrides are code spans (``__`` in a key is not emphasis) and the
    line has no leading ``==``.
    """
    c = comparison
    held = "held out" if c.held_out else f"NOT held out: seeds below {FIRST_HELD_OUT_SEED} are training seeds"
    overrides = ", ".join(f"`{k}={v!r}`" if markdown else f"{k}={v!r}" for k, v in c.overrides.items())
    prefix = "" if markdown else "== "
    return (f"{prefix}{c.scenario}, t_L = {force_text(c.internal_force)} N -- {len(c.seeds)} seeds "
            f"{seeds_text(c.seeds)} ({held}), {c.time_limit:g} s episodes, success: position error < "
            f"{c.position_tolerance:g} m and attitude error < {math.degrees(c.attitude_tolerance):g} deg"
            + (f" -- overrides: {overrides}" if overrides else ""))


def format_comparison(comparison: Comparison) -> str:
    """The header line, one aligned table (one row per contender in no group), the legend, the
    sources with their flags, and the table across training seeds (:func:`format_groups`) if
    runs were grouped."""
    parts = [format_comparison_header(comparison)]
    ungrouped = comparison.ungrouped
    if ungrouped:
        rows = [list(_COLUMNS), *(_row(r) for r in ungrouped)]
        width = max(len(row[0]) for row in rows)
        for row in rows:  # _align right-aligns: pad the labels to left-align them
            row[0] = row[0].ljust(width)
        parts += [align([rows[0], None, *rows[1:]]), textwrap.fill(_LEGEND, width=120)]
    sources = [f"  {r.label}: {r.source}" + (" " if r.source else "") + f"[{_flags_text(r.flags)}]"
               for r in comparison.contenders]
    parts.append("sources:\n" + "\n".join(sources))
    if comparison.groups:
        parts.append(format_groups(comparison))
    return "\n".join(parts)


def format_comparison_markdown(comparison: Comparison, caption: bool = True) -> str:
    """A Markdown table, one row per contender in no group (columns as :func:`format_comparison`),
    then the table across training seeds if runs were grouped.

    Args:
        comparison: from :func:`compare`.
        caption: put the header line (scenario, t_L, seeds, ...) above the table, as a paragraph,
            and the contenders' flags below it.
    """
    blocks = []
    if comparison.ungrouped:
        blocks.append(_markdown_table(_COLUMNS, [_row(r) for r in comparison.ungrouped],
                                      [":---"] + ["---:"] * (len(_COLUMNS) - 2) + [":---"]))
    if comparison.groups:
        blocks.append(format_groups(comparison, markdown=True))
    if not caption:
        return "\n\n".join(blocks)
    flags = "Flags: " + "; ".join(f"{r.label.replace('|', chr(92) + '|')}: {_flags_text(r.flags)}"
                                  for r in comparison.contenders) + "."
    return "\n\n".join([format_comparison_header(comparison, markdown=True), *blocks, flags])


def _markdown_table(columns: Sequence[str], rows: Sequence[Sequence[str]], alignment: Sequence[str]) -> str:
    def cells(row: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |"

    return "\n".join([cells(columns), "|" + "|".join(alignment) + "|", *(cells(r) for r in rows)])


_GROUP_COLUMNS = ("learner", "runs (training seeds)", "success rate", "pos med [m]", "att med [deg]",
                  "conv time [s]", "comm-less", "baseline")
#: Metric -> (format, scale) in the table: attitude errors in degrees.
_GROUP_FORMATS = {"success_rate": ("{:.2f}", 1.0), "median_final_position_error": ("{:.4f}", 1.0),
                  "median_final_attitude_error": ("{:.2f}", 180.0 / math.pi),
                  "median_convergence_time": ("{:.1f}", 1.0)}


def _interval_cell(interval: SeedInterval, pattern: str, scale: float, runs: int) -> str:
    if interval.n == 0:
        return "-"
    text = fmt(interval.mean * scale, pattern)
    if interval.n > 1:
        text += f" [{fmt(interval.low * scale, pattern)}, {fmt(interval.high * scale, pattern)}]"
    return text + (f" (n={interval.n})" if interval.n != runs else "")


def _group_row(group: ContenderGroup) -> List[str]:
    statistics = group.statistics()
    seeds = ", ".join("?" if seed is None else str(seed) for seed in group.training_seeds)
    flags, runs = group.flags, len(group.members)
    return [group.label, f"{runs} ({seeds})",
            *(_interval_cell(statistics[name], *_GROUP_FORMATS[name], runs) for name, _, _ in SEED_METRICS),
            "?" if flags is None else ("yes" if flags.communication_less else "no"),
            "?" if flags is None else flags.baseline_role]


def format_groups(comparison: Comparison, markdown: bool = False) -> str:
    """The table across training seeds: one row per :class:`ContenderGroup`.

    Each metric cell is the mean over the runs of each run's value (success rate; median final
    errors; median convergence time, over the runs with a converged episode, ``n=`` if fewer)
    and its Student-t interval ``[low, high]`` at the comparison's confidence.
    """
    rows = [_group_row(g) for g in comparison.groups]
    level = comparison.groups[0].confidence if comparison.groups else CONFIDENCE
    title = (f"across training seeds: mean over the runs [{level:.0%} Student-t interval over the runs, clipped to "
             f"the metric's range]; the runs' own rows are in the JSON (or use --no-group)")
    if markdown:
        table = _markdown_table(_GROUP_COLUMNS, rows, [":---", "---:", "---:", "---:", "---:", "---:", ":---", ":---"])
        return title[0].upper() + title[1:] + ":\n\n" + table
    table_rows = [list(_GROUP_COLUMNS), *rows]
    width = max(len(row[0]) for row in table_rows)
    for row in table_rows:
        row[0] = row[0].ljust(width)
    return f"{title}\n" + align([table_rows[0], None, *table_rows[1:]])


def comparison_to_dict(comparison: Comparison, include_episodes: bool = True,
                       include_traces: bool = False) -> Dict[str, Any]:
    """The comparison as a JSON-able dict (angles in rad, non-finite numbers as null).

    Args:
        comparison: from :func:`compare`.
        include_episodes: add every contender's per-episode metrics.
        include_traces: with the episodes, add their per-step traces (large).
    """
    c = comparison
    return {
        "scenario": c.scenario,
        "overrides": jsonable(c.overrides),
        "seeds": list(c.seeds),
        "held_out": c.held_out,
        "internal_force": json_float(c.internal_force),
        "position_tolerance": json_float(c.position_tolerance),
        "attitude_tolerance": json_float(c.attitude_tolerance),
        "time_limit": json_float(c.time_limit),
        "contenders": [r.to_dict(include_episodes=include_episodes, include_traces=include_traces)
                       for r in c.contenders],
        "groups": [g.to_dict() for g in c.groups],
    }

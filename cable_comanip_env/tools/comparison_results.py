"""What a comparison returns: each contender's episodes, the runs of one learner pooled across
training seeds, the whole :class:`Comparison`, and its JSON form (:func:`comparison_to_dict`).

Units: SI (m, s, N); angles in radians in every field and JSON value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.jsonable import json_float, jsonable
from cable_comanip_env.analysis.metrics import Summary, summarize
from cable_comanip_env.analysis.seeds import all_held_out
from cable_comanip_env.tools.contenders import ContenderFlags, RunInfo
from cable_comanip_env.tools.seed_stats import CONFIDENCE, SEED_METRICS, SeedInterval, seed_interval

__all__ = ["Comparison", "ContenderGroup", "ContenderResult", "ContenderSummary", "comparison_to_dict",
           "summarize_contender"]

#: A contender's aggregate (the one :class:`~cable_comanip_env.analysis.metrics.Summary`).
ContenderSummary = Summary
#: :func:`cable_comanip_env.analysis.metrics.summarize` under its old name.
summarize_contender = summarize


@dataclass
class ContenderResult:
    """One contender's episodes.

    Attributes:
        label, source, flags, run: from its :class:`~cable_comanip_env.tools.contenders.Contender`.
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
        groups: the runs of one learner across training seeds
            (:func:`~cable_comanip_env.tools.grouping.group_contenders`); empty when not grouped.
        starts: the start set: ``"held-out"`` (the seeds' draws from the training distribution) or
            ``"ood"`` (outside it, :func:`~cable_comanip_env.analysis.seeds.ood_start`).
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
    starts: str = "held-out"

    @property
    def ungrouped(self) -> List[ContenderResult]:
        """The contenders that are in no group, in order."""
        grouped = {id(m) for g in self.groups for m in g.members}
        return [c for c in self.contenders if id(c) not in grouped]

    @property
    def held_out(self) -> bool:
        """True if every seed is in the held-out range
        (>= :data:`~cable_comanip_env.analysis.seeds.FIRST_HELD_OUT_SEED`)."""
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



def comparison_to_dict(comparison: Comparison, include_episodes: bool = True,
                       include_traces: bool = False) -> Dict[str, Any]:
    """The comparison as a JSON-able dict (angles in rad, non-finite numbers as null).

    Args:
        comparison: from :func:`~cable_comanip_env.tools.compare.compare`.
        include_episodes: add every contender's per-episode metrics.
        include_traces: with the episodes, add their per-step traces (large).
    """
    c = comparison
    return {
        "scenario": c.scenario,
        "overrides": jsonable(c.overrides),
        "seeds": list(c.seeds),
        "held_out": c.held_out,
        "starts": c.starts,
        "internal_force": json_float(c.internal_force),
        "position_tolerance": json_float(c.position_tolerance),
        "attitude_tolerance": json_float(c.attitude_tolerance),
        "time_limit": json_float(c.time_limit),
        "contenders": [r.to_dict(include_episodes=include_episodes, include_traces=include_traces)
                       for r in c.contenders],
        "groups": [g.to_dict() for g in c.groups],
    }

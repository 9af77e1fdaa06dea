"""Compare the admittance baseline and learned policies on the same scenario and held-out starts.

The harness behind ``cable-comanip compare``: :func:`compare` evaluates every
:class:`Contender` (a label and a policy factory, see :func:`baseline_contender`) on one
scenario and one list of reset seeds and returns a :class:`Comparison`;
:func:`format_comparison` prints it as one aligned table (one row per contender),
:func:`format_comparison_markdown` as a Markdown table, :func:`comparison_to_dict` as JSON-able
data and :func:`plot_comparison` draws the error curves.

Seed contract (held-out initial states, :mod:`cable_comanip_env.analysis.seeds`): the env draws
its initial state from its own generator, seeded by ``reset(seed=...)``, so the same seed gives
every contender the same start. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED`
(10 000); the default evaluation seeds :data:`HELD_OUT_SEEDS` (10 000 ... 10 019) are therefore
starts no learned policy has been trained on. Evaluating on other seeds is allowed, but the
header then says that the seeds are not held out.

Units: SI (m, s, N); angles are radians in every field and JSON value, degrees only in
printed tables and plots (columns say so).

    >>> from cable_comanip_env.tools.compare import Contender, baseline_contender, compare, format_comparison
    >>> still = Contender("hold still", lambda env: (lambda obs: {a: [0.0, 0.0, 0.0] for a in obs}))
    >>> result = compare([baseline_contender(), still], seeds=range(10_000, 10_002), progress=False,
    ...                  task__time_limit=2.0)
    >>> print(format_comparison(result))  # doctest: +SKIP
"""

from __future__ import annotations

import math
import textwrap
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Sequence, Union

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.jsonable import json_float, jsonable
from cable_comanip_env.analysis.metrics import Summary, summarize
from cable_comanip_env.analysis.rollout import Policy, admittance_policy_factory, rollouts
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS, all_held_out
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.formatting import align, fmt, fmt_deg, force_text, seeds_text, short
from cable_comanip_env.tools.plots import plot_comparison
from cable_comanip_env.tools.progress import EpisodeProgress

__all__ = ["BASELINE_LABEL", "FIRST_HELD_OUT_SEED", "HELD_OUT_SEEDS", "Comparison", "Contender", "ContenderResult",
           "ContenderSummary", "baseline_contender", "compare", "comparison_to_dict", "format_comparison",
           "format_comparison_header", "format_comparison_markdown", "plot_comparison", "seeds_text",
           "summarize_contender"]

BASELINE_LABEL = "admittance"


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
    """

    label: str
    policy_factory: Callable[[Any], Policy]
    source: str = ""


def baseline_contender(label: str = BASELINE_LABEL) -> Contender:
    """The paper's master-slave admittance controller (``baselines.AdmittancePolicy``)."""
    return Contender(label, admittance_policy_factory, "admittance baseline (Tognon et al., RA-L 2018, eq. 3)")


#: A contender's aggregate (the one :class:`~cable_comanip_env.analysis.metrics.Summary`).
ContenderSummary = Summary
#: :func:`cable_comanip_env.analysis.metrics.summarize` under its old name.
summarize_contender = summarize


@dataclass
class ContenderResult:
    """One contender's episodes.

    Attributes:
        label, source: from its :class:`Contender`.
        episodes: one result per seed, in seed order.
    """

    label: str
    source: str
    episodes: List[EpisodeResult]

    def summary(self) -> Summary:
        """Aggregate over the episodes (see :class:`~cable_comanip_env.analysis.metrics.Summary`)."""
        return summarize(self.episodes)

    def to_dict(self, include_episodes: bool = True, include_traces: bool = False) -> Dict[str, Any]:
        """JSON-able: label, source, summary and (if asked) the episodes, with their traces if asked."""
        out: Dict[str, Any] = {"label": self.label, "source": self.source, "summary": self.summary().to_dict()}
        if include_episodes:
            out["episodes"] = [e.to_dict(include_trace=include_traces) for e in self.episodes]
        return out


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
        contenders: one :class:`ContenderResult` per contender, in the given order.
    """

    scenario: str
    overrides: Dict[str, Any]
    seeds: List[int]
    internal_force: float
    position_tolerance: float
    attitude_tolerance: float
    time_limit: float
    contenders: List[ContenderResult] = field(default_factory=list)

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
def compare(contenders: Sequence[Contender], scenario: Union[str, Path] = "paper_regulation",
            seeds: Iterable[int] = HELD_OUT_SEEDS, progress: bool = True, **overrides: Any) -> Comparison:
    """Evaluate every contender on `scenario` for every seed.

    One env is built per contender from (scenario, overrides), all of them before the first
    episode runs, so a bad scenario or override fails at once. Each episode is
    ``rollout(env, contender.policy_factory(env), seed)`` (:mod:`cable_comanip_env.analysis.rollout`);
    as the env reseeds its generator on ``reset(seed=...)``, a seed gives every contender the
    same initial state.

    Args:
        contenders: the policies, e.g. ``[baseline_contender(), Contender("ppo", factory, path)]``.
        scenario: shipped scenario name or YAML path.
        seeds: reset seeds (default :data:`HELD_OUT_SEEDS`); non-negative, no duplicates.
        progress: show a tqdm progress bar on stderr (silently none if tqdm is missing).
        **overrides: config overrides in the env's keyword form (``task__time_limit=5.0``,
            ``internal_force=0.7``).

    Returns:
        The :class:`Comparison`.

    Raises:
        ValueError: no contender, duplicate or empty labels, no seed, a negative or repeated seed.
        ConfigError: unknown scenario or bad override (a ValueError).
    """
    contenders = list(contenders)
    seed_list = [int(s) for s in seeds]
    _check_contenders(contenders)
    _check_seeds(seed_list)
    envs: List[CableComanipEnv] = []
    try:
        for _ in contenders:
            envs.append(CableComanipEnv(scenario, **overrides))
        config = envs[0].config
        comparison = Comparison(
            scenario=str(scenario), overrides=dict(overrides), seeds=seed_list,
            internal_force=config.task.internal_force,
            position_tolerance=config.task.success_position_tolerance,
            attitude_tolerance=config.task.success_attitude_tolerance, time_limit=config.task.time_limit)
        bar = EpisodeProgress(len(contenders) * len(seed_list), progress, "compare")
        try:
            for contender, env in zip(contenders, envs):
                def count(result: EpisodeResult, label: str = contender.label) -> None:
                    bar.done(f"{label} seed={result.label}")

                episodes = rollouts(env, contender.policy_factory, seed_list, on_episode=count)
                comparison.contenders.append(ContenderResult(contender.label, contender.source, episodes))
        finally:
            bar.close()
    finally:
        for env in envs:
            env.close()
    return comparison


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
    """The header line, one aligned table (one row per contender), the legend and the sources."""
    rows = [list(_COLUMNS), *(_row(r) for r in comparison.contenders)]
    width = max(len(row[0]) for row in rows)
    for row in rows:  # _align right-aligns: pad the labels to left-align them
        row[0] = row[0].ljust(width)
    table = align([rows[0], None, *rows[1:]])
    sources = [f"  {r.label}: {r.source}" for r in comparison.contenders if r.source]
    parts = [format_comparison_header(comparison), table, textwrap.fill(_LEGEND, width=120)]
    if sources:
        parts.append("sources:\n" + "\n".join(sources))
    return "\n".join(parts)


def format_comparison_markdown(comparison: Comparison, caption: bool = True) -> str:
    """A Markdown table, one row per contender (columns as :func:`format_comparison`).

    Args:
        comparison: from :func:`compare`.
        caption: put the header line (scenario, t_L, seeds, ...) above the table, as a paragraph.
    """
    def cells(row: Sequence[str]) -> str:
        return "| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |"

    align = [":---"] + ["---:"] * (len(_COLUMNS) - 2) + [":---"]
    lines = [cells(_COLUMNS), "|" + "|".join(align) + "|", *(cells(_row(r)) for r in comparison.contenders)]
    table = "\n".join(lines)
    if not caption:
        return table
    return format_comparison_header(comparison, markdown=True) + "\n\n" + table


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
    }

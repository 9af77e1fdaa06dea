"""Compare the admittance baseline and learned policies on the same scenario and held-out starts.

The harness behind ``cable-comanip compare``: :func:`compare` evaluates every
:class:`Contender` (a label and a policy factory, see :func:`baseline_contender`) on one
scenario and one list of reset seeds and returns a :class:`Comparison`;
:func:`format_comparison` prints it as one aligned table (one row per contender),
:func:`format_comparison_markdown` as a Markdown table, :func:`comparison_to_dict` as JSON-able
data and :func:`plot_comparison` draws the error curves.

Seed contract (held-out initial states): the env draws its initial state from its own
generator, seeded by ``reset(seed=...)``, so the same seed gives every contender the same
start. Training code uses only seeds below :data:`FIRST_HELD_OUT_SEED` (10 000; see
:func:`check_training_seeds`); the default evaluation seeds :data:`HELD_OUT_SEEDS`
(10 000 ... 10 019) are therefore starts no learned policy has been trained on. Evaluating on
other seeds is allowed, but the header then says that the seeds are not held out.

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
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.evaluate import (
    MATPLOTLIB_HINT,
    EpisodeResult,
    Policy,
    _align,
    _fmt,
    _fmt_deg,
    _json_float,
    _json_value,
    _nan_reduce,
    _progress_bar,
    admittance_policy_factory,
    force_text,
    rollout,
)

#: Seeds from here on are reserved for evaluation; training uses only seeds below it.
FIRST_HELD_OUT_SEED = 10_000
#: The default evaluation seeds: 20 starts that training never sees.
HELD_OUT_SEEDS = tuple(range(FIRST_HELD_OUT_SEED, FIRST_HELD_OUT_SEED + 20))

BASELINE_LABEL = "admittance"


def check_training_seeds(seeds: Iterable[int]) -> None:
    """Raise ValueError if a training seed collides with the held-out range (>= 10 000).

    For training code: call it on every seed given to ``env.reset`` or to a vectorised env
    (with its per-env offsets), so that :data:`HELD_OUT_SEEDS` stay unseen.
    """
    clashing = sorted({int(s) for s in seeds if int(s) >= FIRST_HELD_OUT_SEED})
    if clashing:
        raise ValueError(f"training seed {clashing[0]} is >= {FIRST_HELD_OUT_SEED}: seeds from "
                         f"{FIRST_HELD_OUT_SEED} on are held out for evaluation")


# ---------------------------------------------------------------------------- data
@dataclass
class Contender:
    """One policy to compare.

    Attributes:
        label: its name in tables, plots and JSON; unique within a comparison.
        policy_factory: ``env -> policy`` with ``policy(observations) -> actions`` on the
            parallel env's per-agent dicts (as :data:`cable_comanip_env.tools.evaluate.PolicyFactory`);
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


@dataclass
class ContenderSummary:
    """Aggregate over the episodes (seeds) of one contender.

    Statistics of errors, tensions and returns ignore NaN values (a metric a wrapper dropped);
    such an episode still counts in ``episodes`` and, as a failure, in ``success_rate``.

    Attributes:
        episodes: number of episodes.
        successes: episodes that ended successful (see ``EpisodeResult.success``).
        success_rate: successes / episodes, in [0, 1].
        median_final_position_error, p90_final_position_error: median and 90th percentile
            (``np.percentile``, linear interpolation) of the final load position error [m].
        median_final_attitude_error, p90_final_attitude_error: the same for the final
            attitude error [rad].
        converged: episodes whose errors settled below the success tolerances.
        median_convergence_time: median over the converged episodes only [s]; None if none.
        max_peak_tension: largest cable tension over every episode [N] (the worst case).
        median_peak_tension: median over the episodes of each one's peak tension [N].
        mean_control_effort: mean of the episodes' control efforts, in [0, 1] [-].
        mean_return, std_return: mean and population standard deviation (ddof=0) of the
            episode returns [-].
        terminations: reason -> number of episodes the env terminated for it (episodes that
            ran to the time limit are not listed), sorted by reason.
    """

    episodes: int
    successes: int
    success_rate: float
    median_final_position_error: float
    p90_final_position_error: float
    median_final_attitude_error: float
    p90_final_attitude_error: float
    converged: int
    median_convergence_time: Optional[float]
    max_peak_tension: float
    median_peak_tension: float
    mean_control_effort: float
    mean_return: float
    std_return: float
    terminations: Dict[str, int]

    @property
    def terminated(self) -> int:
        """Number of episodes the env terminated before the time limit."""
        return sum(self.terminations.values())

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able (angles in rad; non-finite values become None)."""
        out: Dict[str, Any] = {name: _json_float(value) if isinstance(value, float) else value
                               for name, value in self.__dict__.items()}
        out["terminations"] = dict(self.terminations)
        out["terminated"] = self.terminated
        return out


def summarize_contender(episodes: Sequence[EpisodeResult]) -> ContenderSummary:
    """Aggregate a contender's episode results (see :class:`ContenderSummary`)."""
    count = len(episodes)
    successes = sum(bool(e.success) for e in episodes)
    converged = [e.convergence_time for e in episodes if e.convergence_time is not None]
    position = [e.final_position_error for e in episodes]
    attitude = [e.final_attitude_error for e in episodes]
    peaks = [e.peak_tension for e in episodes]
    returns = [e.episode_return for e in episodes]
    reasons = Counter(e.termination_reason for e in episodes if e.termination_reason is not None)
    return ContenderSummary(
        episodes=count,
        successes=successes,
        success_rate=successes / count if count else math.nan,
        median_final_position_error=_nan_percentile(position, 50),
        p90_final_position_error=_nan_percentile(position, 90),
        median_final_attitude_error=_nan_percentile(attitude, 50),
        p90_final_attitude_error=_nan_percentile(attitude, 90),
        converged=len(converged),
        median_convergence_time=float(np.median(converged)) if converged else None,
        max_peak_tension=_nan_reduce(np.nanmax, peaks),
        median_peak_tension=_nan_percentile(peaks, 50),
        mean_control_effort=_nan_reduce(np.nanmean, [e.control_effort for e in episodes]),
        mean_return=_nan_reduce(np.nanmean, returns),
        std_return=_nan_reduce(np.nanstd, returns),
        terminations=dict(sorted(reasons.items())),
    )


def _nan_percentile(values, q: float) -> float:
    return _nan_reduce(lambda a: np.nanpercentile(a, q), values)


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

    def summary(self) -> ContenderSummary:
        return summarize_contender(self.episodes)

    def to_dict(self, include_episodes: bool = True, include_traces: bool = False) -> Dict[str, Any]:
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
        return all(s >= FIRST_HELD_OUT_SEED for s in self.seeds)

    @property
    def labels(self) -> List[str]:
        return [c.label for c in self.contenders]

    @property
    def results(self) -> Dict[str, List[EpisodeResult]]:
        """Label -> that contender's episodes (in seed order)."""
        return {c.label: c.episodes for c in self.contenders}

    def summaries(self) -> Dict[str, ContenderSummary]:
        """Label -> :class:`ContenderSummary`, in contender order."""
        return {c.label: c.summary() for c in self.contenders}


# ---------------------------------------------------------------------------- running
def compare(contenders: Sequence[Contender], scenario: Union[str, Path] = "paper_regulation",
            seeds: Iterable[int] = HELD_OUT_SEEDS, progress: bool = True, **overrides: Any) -> Comparison:
    """Evaluate every contender on `scenario` for every seed.

    One env is built per contender from (scenario, overrides), all of them before the first
    episode runs, so a bad scenario or override fails at once. Each episode is
    ``evaluation.rollout(env, contender.policy_factory(env), seed)``; as the env reseeds its
    generator on ``reset(seed=...)``, a seed gives every contender the same initial state.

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
    seeds = [int(s) for s in seeds]
    _check_contenders(contenders)
    _check_seeds(seeds)
    envs = [CableComanipEnv(scenario, **overrides) for _ in contenders]
    bar = _progress_bar(len(contenders) * len(seeds), progress)
    if bar is not None:
        bar.set_description("compare")
    config = envs[0].config
    comparison = Comparison(
        scenario=str(scenario), overrides=dict(overrides), seeds=seeds,
        internal_force=config.task.internal_force,
        position_tolerance=config.task.success_position_tolerance,
        attitude_tolerance=config.task.success_attitude_tolerance, time_limit=config.task.time_limit)
    try:
        for contender, env in zip(contenders, envs):
            episodes = []
            for seed in seeds:
                if bar is not None:
                    bar.set_postfix_str(f"{contender.label} seed={seed}")
                episodes.append(rollout(env, contender.policy_factory(env), seed))
                if bar is not None:
                    bar.update()
            comparison.contenders.append(ContenderResult(contender.label, contender.source, episodes))
    finally:
        if bar is not None:
            bar.close()
        for env in envs:
            env.close()
    return comparison


def _check_contenders(contenders: Sequence[Contender]) -> None:
    if not contenders:
        raise ValueError("contenders is empty: compare needs at least one policy")
    seen = set()
    for contender in contenders:
        label = contender.label
        if not isinstance(label, str) or not label.strip():
            raise ValueError(f"contender label {label!r}: expected a non-empty string")
        if label in seen:
            raise ValueError(f"duplicate contender label {label!r}: labels name the table rows and must be unique")
        seen.add(label)
        if not callable(contender.policy_factory):
            raise ValueError(f"contender {label!r}: policy_factory is not callable")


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
           "in brackets); peak T: largest cable tension of any episode; effort: mean squared normalised action; "
           "return: mean ± std over the episodes (an episode ended early sums fewer negative rewards: compare "
           "returns with the terminations in mind); terminated: episodes ended early, by reason")


def _row(result: ContenderResult) -> List[str]:
    s = result.summary()
    conv = "-" if s.median_convergence_time is None else f"{s.median_convergence_time:.2f}"
    terminated = ", ".join(f"{n} {reason}" for reason, n in s.terminations.items()) or "-"
    return [
        result.label, f"{s.successes}/{s.episodes}",
        _fmt(s.median_final_position_error, "{:.4f}"), _fmt(s.p90_final_position_error, "{:.4f}"),
        _fmt_deg(s.median_final_attitude_error), _fmt_deg(s.p90_final_attitude_error),
        f"{conv} ({s.converged}/{s.episodes})", _fmt(s.max_peak_tension, "{:.2f}"),
        _fmt(s.mean_control_effort, "{:.2e}"),
        f"{_fmt(s.mean_return, '{:.2f}')} ± {_fmt(s.std_return, '{:.2f}')}", terminated,
    ]


def seeds_text(seeds: Sequence[int]) -> str:
    """Seeds for display: ``10000-10019`` for a run of consecutive seeds, else a short list."""
    seeds = list(seeds)
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    if len(seeds) > 8:
        return ", ".join(map(str, seeds[:6])) + f", ... ({len(seeds)} seeds)"
    return ", ".join(map(str, seeds))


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
    table = _align([rows[0], None, *rows[1:]])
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
        "overrides": _json_value(c.overrides),
        "seeds": list(c.seeds),
        "held_out": c.held_out,
        "internal_force": _json_float(c.internal_force),
        "position_tolerance": _json_float(c.position_tolerance),
        "attitude_tolerance": _json_float(c.attitude_tolerance),
        "time_limit": _json_float(c.time_limit),
        "contenders": [r.to_dict(include_episodes=include_episodes, include_traces=include_traces)
                       for r in c.contenders],
    }


# ---------------------------------------------------------------------------- plot
_LOG_FLOOR = 1e-6  # log axis: an exact zero would vanish from it


def _stacked(episodes: Sequence[EpisodeResult], name: str) -> np.ndarray:
    """(episodes, samples) of one trace field; an episode that ended early holds its last value."""
    length = max(len(e.trace.time) for e in episodes)
    rows = []
    for episode in episodes:
        values = np.asarray(getattr(episode.trace, name), dtype=float)
        rows.append(np.concatenate([values, np.full(length - len(values), values[-1])]))
    return np.vstack(rows)


def _bands(values: np.ndarray):
    """Median, 10th and 90th percentile per sample (NaN ignored; all-NaN samples stay NaN)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column
        return (np.nanmedian(values, axis=0), np.nanpercentile(values, 10, axis=0),
                np.nanpercentile(values, 90, axis=0))


def plot_comparison(comparison: Comparison, path: Union[str, Path], title: Optional[str] = None) -> Path:
    """Position and attitude error over time, per contender, saved as an image.

    Two panels (log y): load position error [m] and attitude error [deg]. Per contender the
    median over its episodes, with the 10-90 % band shaded; an episode that was terminated
    early holds its last value (so it still counts); the success tolerances are dashed. Uses
    matplotlib's Agg backend (no display needed).

    Args:
        comparison: from :func:`compare`.
        path: output file; the format follows its suffix (``.png``).
        title: figure title; default the scenario, t_L and number of seeds.

    Raises:
        ImportError: matplotlib is not installed (message: how to install it).
        ValueError: the comparison holds no episodes.
    """
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise ImportError(MATPLOTLIB_HINT) from error
    results = [r for r in comparison.contenders if r.episodes]
    if not results:
        raise ValueError("plot_comparison needs at least one contender with episodes")
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    for index, result in enumerate(results):
        color = f"C{index % 10}"
        longest = max(result.episodes, key=lambda e: len(e.trace.time))
        time = longest.trace.time
        for axis, name, scale in ((top, "position_error", 1.0), (bottom, "attitude_error", 180.0 / math.pi)):
            median, low, high = (np.maximum(v * scale, _LOG_FLOOR) for v in _bands(_stacked(result.episodes, name)))
            axis.semilogy(time, median, color=color, lw=1.4, label=f"{result.label} (median)")
            axis.fill_between(time, low, high, color=color, alpha=0.2, lw=0)
    top.axhline(comparison.position_tolerance, color="k", ls="--", lw=0.8, label="success tolerance")
    bottom.axhline(math.degrees(comparison.attitude_tolerance), color="k", ls="--", lw=0.8)
    top.set_ylabel("load position error [m]")
    bottom.set_ylabel("load attitude error [deg]")
    bottom.set_xlabel("time [s]")
    for axis in (top, bottom):
        axis.grid(True, which="both", alpha=0.3)
    top.legend(fontsize="small", loc="best")
    default = (f"{comparison.scenario}, t_L = {force_text(comparison.internal_force)} N, "
               f"{len(comparison.seeds)} seeds: median and 10-90 % band")
    figure.suptitle(title or default)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path

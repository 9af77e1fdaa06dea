"""Error curves of evaluations and comparisons (matplotlib, imported only when plotting).

Both figures show the load position error [m] and attitude error [deg] over time on log axes,
with the success tolerances dashed; they use matplotlib's Agg backend (no display needed).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, List, Optional, Protocol, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.metrics import nan_percentile_bands
from cable_comanip_env.tools.formatting import force_text, short



# What the plots read of evaluate's CaseResult and compare's Comparison (those modules import
# this one, so it cannot import them back).
class _Case(Protocol):
    scenario: str
    internal_force: float
    position_tolerance: float
    attitude_tolerance: float
    episodes: List[EpisodeResult]


class _Contender(Protocol):
    label: str
    episodes: List[EpisodeResult]


class _Group(Protocol):
    label: str

    @property
    def members(self) -> Sequence[_Contender]: ...


class _Comparison(Protocol):
    scenario: str
    internal_force: float
    position_tolerance: float
    attitude_tolerance: float
    seeds: List[int]

    @property
    def contenders(self) -> Sequence[_Contender]: ...

    @property
    def groups(self) -> Sequence[_Group]: ...

MATPLOTLIB_HINT = 'plotting needs matplotlib: pip install "cable-comanip-env[eval]"'
_LOG_FLOOR = 1e-6  # errors are plotted on a log axis; an exact zero would vanish from it


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend.

    Raises:
        ImportError: matplotlib is not installed (message: how to install it).
    """
    try:  # matplotlib is an optional extra ("eval")
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise ImportError(MATPLOTLIB_HINT) from error
    return plt


def check_plot_path(path: Union[str, Path]) -> None:
    """Raise ValueError now if matplotlib cannot write an image to `path` by its suffix.

    Call it before a long run: a figure that cannot be saved should not cost the run.

    Raises:
        ImportError: matplotlib is not installed.
        ValueError: no suffix, or one matplotlib has no writer for.
    """
    figure = pyplot().figure()
    try:
        formats = figure.canvas.get_supported_filetypes()
    finally:
        pyplot().close(figure)
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise ValueError(f"plot file {short(path)}: the suffix must name an image format "
                         f"({', '.join('.' + f for f in sorted(formats))})")


def _log_values(values: np.ndarray) -> np.ndarray:
    return np.maximum(values, _LOG_FLOOR)


def _finish(figure: Any, axes: Any, tolerances: Sequence[Tuple[float, float]], title: str,
            path: Union[str, Path], legend_outside: bool = False) -> Path:
    """Tolerance lines ((position [m], attitude [rad]) per column), labels, grid, title, the legend
    (right of the axes with `legend_outside`, where many curves would hide the data); save to
    `path` and close the figure."""
    plt = pyplot()
    for top, bottom, (position_tolerance, attitude_tolerance) in zip(axes[0], axes[1], tolerances):
        top.axhline(position_tolerance, color="k", ls="--", lw=0.8)
        bottom.axhline(math.degrees(attitude_tolerance), color="k", ls="--", lw=0.8)
        bottom.set_xlabel("time [s]")
        top.grid(True, which="both", alpha=0.3)
        bottom.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("load position error [m]")
    axes[1][0].set_ylabel("load attitude error [deg]")
    if legend_outside:
        axes[0][-1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    else:
        axes[0][-1].legend(fontsize="small", loc="best")
    figure.suptitle(title)
    figure.tight_layout()
    out = Path(path)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def plot_cases(cases: Sequence[_Case], path: Union[str, Path], title: Optional[str] = None) -> Path:
    """Position and attitude error over time for every case and seed (log y), saved as an image.

    One column per case; top row position error [m], bottom row attitude error [deg], with the
    success tolerances dashed.

    Args:
        cases: from :func:`cable_comanip_env.tools.evaluate.evaluate_cases`; must not be empty.
        path: output file; the format follows its suffix (``.png``).
        title: figure title; default the scenario name.

    Raises:
        ImportError: matplotlib is not installed (message: how to install it).
        ValueError: no case.
    """
    plt = pyplot()
    if not cases:
        raise ValueError("plot_cases needs at least one case")
    columns = len(cases)
    figure, axes = plt.subplots(2, columns, figsize=(4.2 * columns, 6.0), sharex="col", sharey="row", squeeze=False)
    for column, case in enumerate(cases):
        top, bottom = axes[0, column], axes[1, column]
        for episode in case.episodes:
            trace = episode.trace
            label = "near-target start" if episode.seed is None else f"seed {episode.label}"
            top.semilogy(trace.time, _log_values(trace.position_error), lw=1.0, label=label)
            bottom.semilogy(trace.time, _log_values(np.degrees(trace.attitude_error)), lw=1.0, label=label)
        top.set_title(f"t_L = {force_text(case.internal_force)} N")
    return _finish(figure, axes, [(c.position_tolerance, c.attitude_tolerance) for c in cases],
                   f"{title or cases[0].scenario} (dashed: success tolerances)", path)


def _stacked(episodes: Sequence[EpisodeResult], name: str) -> np.ndarray:
    """(episodes, samples) of one trace field; an episode that ended early holds its last value."""
    length = max(len(e.trace.time) for e in episodes)
    rows = []
    for episode in episodes:
        values = np.asarray(getattr(episode.trace, name), dtype=float)
        rows.append(np.concatenate([values, np.full(length - len(values), values[-1])]))
    return np.vstack(rows)


def comparison_series(comparison: _Comparison) -> List[Tuple[str, List[EpisodeResult]]]:
    """The curves of :func:`plot_comparison`: (legend label, episodes) per contender in no group,
    in contender order, and one per group of runs (a learner trained with several seeds: all its
    runs' episodes pooled, labelled with the number of runs) where its first run stands."""
    first_member = {id(g.members[0]): g for g in comparison.groups if g.members}
    grouped = {id(m) for g in comparison.groups for m in g.members}
    series: List[Tuple[str, List[EpisodeResult]]] = []
    for contender in comparison.contenders:
        if id(contender) in first_member:
            group = first_member[id(contender)]
            episodes = [e for member in group.members for e in member.episodes]
            series.append((f"{group.label} ({len(group.members)} runs)", episodes))
        elif id(contender) not in grouped:
            series.append((contender.label, list(contender.episodes)))
    return [(label, episodes) for label, episodes in series if episodes]


def plot_comparison(comparison: _Comparison, path: Union[str, Path], title: Optional[str] = None) -> Path:
    """Position and attitude error over time, per contender, saved as an image.

    Two panels (log y): load position error [m] and attitude error [deg]. Per curve the median
    over its episodes, with the 10-90 % band shaded; an episode that was terminated early holds
    its last value (so it still counts); the success tolerances are dashed. The runs of one
    learner trained with several seeds (the comparison's groups) are one curve over all their
    episodes (:func:`comparison_series`), so the figure has as many curves as the tables have rows.

    Args:
        comparison: from :func:`cable_comanip_env.tools.compare.compare`.
        path: output file; the format follows its suffix (``.png``).
        title: figure title; default the scenario, t_L and number of seeds.

    Raises:
        ImportError: matplotlib is not installed (message: how to install it).
        ValueError: the comparison holds no episodes.
    """
    plt = pyplot()
    series = comparison_series(comparison)
    if not series:
        raise ValueError("plot_comparison needs at least one contender with episodes")
    crowded = len(series) > 4  # a wider figure, lighter bands and the legend beside the axes
    figure, axes = plt.subplots(2, 1, figsize=(11.0 if crowded else 8.0, 6.5), sharex=True, squeeze=False)
    top, bottom = axes[0, 0], axes[1, 0]
    palette = "tab10" if len(series) <= 10 else "tab20"
    colors = plt.get_cmap(palette).colors
    for index, (label, episodes) in enumerate(series):
        color = colors[index % len(colors)]
        time = max(episodes, key=lambda e: len(e.trace.time)).trace.time
        for axis, name, scale in ((top, "position_error", 1.0), (bottom, "attitude_error", 180.0 / math.pi)):
            median, low, high = (_log_values(v * scale) for v in nan_percentile_bands(_stacked(episodes, name)))
            axis.semilogy(time, median, color=color, lw=1.4, label=f"{label} (median)")
            axis.fill_between(time, low, high, color=color, alpha=0.15 if crowded else 0.2, lw=0)
    top.plot([], [], color="k", ls="--", lw=0.8, label="success tolerance")  # legend entry of the dashed lines
    default = (f"{comparison.scenario}, t_L = {force_text(comparison.internal_force)} N, "
               f"{len(comparison.seeds)} seeds: median and 10-90 % band")
    return _finish(figure, axes, [(comparison.position_tolerance, comparison.attitude_tolerance)], title or default,
                   path, legend_outside=crowded)

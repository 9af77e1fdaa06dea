"""A comparison as tables: the aligned text table of ``cable-comanip compare`` and the Markdown table.

:func:`format_comparison` prints the header line (:func:`format_comparison_header`), one row per
contender in no group, the legend and the sources with their flags, then the table across
training seeds (:func:`format_groups`, one row per group of runs of one learner);
:func:`format_comparison_markdown` gives the same as Markdown.

Units: SI (m, s, N); angles in degrees in the tables (columns say so).
"""

from __future__ import annotations

import math
import textwrap
from typing import List, Optional, Sequence

from cable_comanip_env.tools.comparison_results import Comparison, ContenderGroup, ContenderResult
from cable_comanip_env.tools.contenders import ContenderFlags
from cable_comanip_env.tools.formatting import align, fmt, fmt_deg, force_text, seeds_text, starts_text
from cable_comanip_env.tools.seed_stats import CONFIDENCE, SEED_METRICS, SeedInterval

__all__ = ["format_comparison", "format_comparison_header", "format_comparison_markdown", "format_groups"]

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
    held = starts_text(c.seeds, c.starts)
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
        parts += [_text_table(_COLUMNS, [_row(r) for r in ungrouped]), textwrap.fill(_LEGEND, width=120)]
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
        comparison: from :func:`~cable_comanip_env.tools.compare.compare`.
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


def _text_table(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """The column names, a rule and the rows, aligned: the first column (the labels) left, the others right."""
    table = [list(columns), *(list(row) for row in rows)]
    width = max(len(row[0]) for row in table)
    for row in table:  # align right-aligns: pad the labels to left-align them
        row[0] = row[0].ljust(width)
    return align([table[0], None, *table[1:]])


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
    return f"{title}\n" + _text_table(_GROUP_COLUMNS, rows)


def _flags_text(flags: Optional[ContenderFlags]) -> str:
    """The flags in words (``communication-less, baseline partner robot``), for the sources and the caption."""
    if flags is None:
        return "flags unknown"
    local = "communication-less" if flags.communication_less else "with communication"
    role = {"self": "is the baseline", "partner": "baseline partner robot", "residual": "residual on the baseline",
            "none": "no baseline"}[flags.baseline_role]
    return f"{local}, {role}"

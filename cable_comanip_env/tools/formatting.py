"""Plain-text presentation shared by the evaluation and the comparison: aligned tables, numbers.

Angles are radians in every field; the tables show degrees (:func:`fmt_deg`), and say so.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence

from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, all_held_out

#: Longest value quoted whole in an error message; longer ones are cut.
SHORT_QUOTE = 60


def align(rows: Sequence[Optional[Sequence[str]]]) -> str:
    """Right-aligned columns; a None row is a rule. The last column is left-aligned text.

    Args:
        rows: the table's rows (every row the same number of cells), None for a rule.
    """
    cells = [r for r in rows if r is not None]
    widths = [max(len(r[i]) for r in cells) for i in range(len(cells[0]))]
    rule = "-" * (sum(widths) + 2 * (len(widths) - 1))
    lines: List[str] = []
    for row in rows:
        if row is None:
            lines.append(rule)
            continue
        parts = [cell.rjust(w) for cell, w in zip(row[:-1], widths[:-1])] + [row[-1].ljust(widths[-1])]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines)


def short(value: Any, limit: int = SHORT_QUOTE) -> str:
    """``repr(str(value))`` for an error message, cut to about `limit` characters (with the full
    length) if longer, so that a huge value never floods the terminal."""
    text = str(value)
    if len(text) <= limit:
        return repr(text)
    return repr(text[:limit - 20] + "..." + text[-10:]) + f" ({len(text)} characters)"


def fmt(value: Optional[float], pattern: str) -> str:
    """`value` with `pattern` (``"{:.4f}"``); ``-`` for None, ``nan`` for a non-finite value."""
    if value is None:
        return "-"
    if not math.isfinite(value):
        return "nan"
    return pattern.format(value)


def fmt_deg(value: Optional[float]) -> str:
    """An angle [rad] shown in degrees with two decimals (``-`` for None)."""
    return fmt(None if value is None else math.degrees(value), "{:.2f}")


def force_text(internal_force: float) -> str:
    """t_L [N] for display: signed (+1.5, -1), and a plain 0 for zero."""
    return "0" if internal_force == 0 else f"{internal_force:+g}"


def seeds_text(seeds: Sequence[int]) -> str:
    """Seeds for display: ``10000-10019`` for a run of consecutive seeds, else a short list."""
    seeds = list(seeds)
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    if len(seeds) > 8:
        return ", ".join(map(str, seeds[:6])) + f", ... ({len(seeds)} seeds)"
    return ", ".join(map(str, seeds))


def starts_text(seeds: Sequence[int], starts: str) -> str:
    """What the starts of a table are, for its header: whether the seeds are held out, and whether
    the starts lie outside the training distribution (``starts="ood"``)."""
    text = "held out" if all_held_out(seeds) else f"NOT held out: seeds below {FIRST_HELD_OUT_SEED} are training seeds"
    if starts == "ood":
        text += "; out-of-distribution starts: farther and more turned than training's"
    return text

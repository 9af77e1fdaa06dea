"""An optional progress bar over episodes (tqdm, when installed and stderr is a terminal)."""

from __future__ import annotations

from typing import Any, Optional


class EpisodeProgress:
    """Counts episodes on a tqdm bar; does nothing when disabled or tqdm is missing.

    Args:
        total: episodes to run.
        enabled: False for no bar at all.
        description: the bar's name (``evaluate``, ``compare``).
    """

    def __init__(self, total: int, enabled: bool, description: str) -> None:
        self._bar: Optional[Any] = None
        if not enabled:
            return
        try:
            from tqdm.auto import tqdm  # optional extra ("eval")
        except ImportError:
            return
        # disable=None: no bar when stderr is not a terminal (logs, CI), where it would be noise.
        self._bar = tqdm(total=total, unit="episode", desc=description, leave=False, disable=None)

    def done(self, text: str) -> None:
        """Count one finished episode, named by `text` (``t_L=+1.5 N seed=3``)."""
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.update()

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()

"""The trained runs shipped with the package (``cable-comanip compare --pretrained``).

Each subdirectory of ``cable_comanip_env/pretrained/`` is a data-only run directory as written
by :func:`~cable_comanip_env.learning.train.train`, or a team of two such runs, one per robot
(:mod:`~cable_comanip_env.learning.team`) (policy weights, normalisation statistics,
the exact config and training settings, metadata), small enough to ship. Its ``train.yaml``
and ``metadata.json`` say which budget, seed and source commit made it; ``docs/run_format.md``
how to reproduce one.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import List

from cable_comanip_env.learning.run_format import POLICY_FILE
from cable_comanip_env.learning.team import TEAM_FILE


def pretrained_directory() -> Path:
    """Where the shipped runs live."""
    return Path(str(resources.files("cable_comanip_env") / "pretrained"))


def pretrained_runs() -> List[Path]:
    """The shipped run directories, sorted by name.

    Raises:
        FileNotFoundError: the package ships none (a build without them).
    """
    root = pretrained_directory()
    runs = sorted(p for p in root.iterdir() if (p / POLICY_FILE).is_file()) if root.is_dir() else []
    if not runs:
        raise FileNotFoundError(f"no pretrained runs in {root}")
    return runs


def pretrained_teams() -> List[Path]:
    """The shipped team directories (:mod:`~cable_comanip_env.learning.team`), sorted by name; may be empty."""
    root = pretrained_directory()
    return sorted(p for p in root.iterdir() if (p / TEAM_FILE).is_file()) if root.is_dir() else []

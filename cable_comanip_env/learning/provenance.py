"""Where a run came from: the installed package versions and the source checkout's git commit."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Dict, Optional

from cable_comanip_env.task.step_kernel import StepKernel

#: The packages a run's numbers depend on, recorded in its ``metadata.json``.
PACKAGES = ("cable-comanip-env", "stable-baselines3", "torch", "gymnasium", "pettingzoo", "mujoco", "numpy", "scipy")


def package_versions() -> Dict[str, Optional[str]]:
    """Installed versions of the packages a run depends on (None: not installed), and Python's.

    ``step_kernel`` says whether the compiled step kernel is built (``"compiled"``) or not
    (``"python"``): the single env gives the same numbers either way, but the batched env's task
    (NumPy or the kernel's) agrees only to rounding, so a batched training run reproduces bit for
    bit only on an installation of the same kind."""
    versions: Dict[str, Optional[str]] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = None
    versions["step_kernel"] = "python" if StepKernel is None else "compiled"
    return versions


def git_commit() -> Optional[str]:
    """The source checkout's commit (``+dirty`` if tracked files are modified), or None outside a
    git checkout (an installed wheel) or without git."""
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty else "") if commit else None

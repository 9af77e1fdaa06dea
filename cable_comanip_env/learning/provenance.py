"""Where a run came from: the installed package versions, the machine and the source checkout's git commit."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Dict, Optional

#: The packages a run's numbers depend on, recorded in its ``metadata.json``.
PACKAGES = ("cable-comanip-env", "stable-baselines3", "torch", "gymnasium", "pettingzoo", "mujoco", "numpy", "scipy",
            "numba")


def package_versions() -> Dict[str, Optional[str]]:
    """Installed versions of the packages a run depends on (None: not installed), and Python's.

    numba compiles the task's numbers (``task.kernels``) for this machine's CPU: a run reproduces
    bit for bit on the same versions and CPU kind."""
    versions: Dict[str, Optional[str]] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else ``platform.processor()``."""
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            fields = [line.split(":", 1) for line in cpuinfo if ":" in line]
    except OSError:
        fields = []
    # x86 names the CPU in "model name"; some ARM kernels only in "Hardware".
    for wanted in ("model name", "hardware"):
        for key, value in fields:
            if key.strip().lower() == wanted and value.strip():
                return value.strip()
    return platform.processor() or "unknown"


def machine_record() -> Dict[str, Optional[str]]:
    """The machine a run was trained on: the platform, the processor, the CPU's model name and the
    instruction set torch's CPU kernels run with (``torch.backends.cpu.get_cpu_capability()``, e.g.
    ``AVX2`` or ``AVX512``; None without torch). Training repeats bit for bit only where these
    (and the versions) agree: two CPUs whose torch kernels take different instruction sets round
    differently, and one seed's run then takes another course."""
    try:
        import torch
        capability: Optional[str] = torch.backends.cpu.get_cpu_capability()
    except ImportError:
        capability = None
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu": cpu_model(), "torch_cpu_capability": capability}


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

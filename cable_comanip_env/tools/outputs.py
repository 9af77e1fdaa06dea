"""Output files of the command line: checked before a run, written as strict JSON after it.

A run that cannot write its results should fail before it starts, not after minutes of
rollouts: :func:`check_output_file` and :func:`check_output_dir` raise a one-line
``ValueError`` for a missing, non-directory or read-only folder.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, Optional, TextIO, Union

from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.tools.formatting import short

def check_output_file(path: Union[str, Path], option: str) -> None:
    """Raise ValueError unless a file can be written at `path`.

    Args:
        path: the file to (over)write; its folder must exist.
        option: the command-line option naming it, for the message (``--json``).

    Raises:
        ValueError: `path` is a directory, its folder is missing, not a directory or not
            writable, or the file exists and is read-only.
    """
    target = Path(path)
    if str(path) == "" or target.is_dir():
        raise ValueError(f"{option} {short(path)} is a directory (or empty): give a file name")
    folder = target.parent
    _check_folder(folder, option, path)
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"{option} {short(path)}: the file exists and is not writable")


def check_output_dir(path: Union[str, Path], option: str) -> None:
    """Raise ValueError unless a directory can be created (or written) at `path`.

    Missing parents are fine (they are created); the nearest existing one must be a
    writable directory.

    Raises:
        ValueError: `path` is an existing file, or its nearest existing ancestor is not a
            writable directory.
    """
    target = Path(path)
    if str(path) == "":
        raise ValueError(f"{option} is empty: give a directory")
    if target.exists() and not target.is_dir():
        raise ValueError(f"{option} {short(path)} exists and is not a directory")
    existing = target
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    _check_folder(existing if existing.exists() else Path("."), option, path)


def _check_folder(folder: Path, option: str, path: Union[str, Path]) -> None:
    if not folder.exists():
        raise ValueError(f"{option} {short(path)}: the folder {short(folder)} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{option} {short(path)}: {short(folder)} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {short(path)}: the folder {short(folder)} is not writable")


def write_json(payload: Any, target: Union[str, Path], stdout: Optional[TextIO] = None) -> None:
    """Write `payload` as indented JSON to the file `target`, or to stdout for ``-``.

    The payload goes through :func:`cable_comanip_env.analysis.jsonable.jsonable` (non-finite
    numbers become null, NumPy values plain ones), so the file is strict JSON.
    """
    text = json.dumps(jsonable(payload), indent=2, allow_nan=False)
    if str(target) == "-":
        print(text, file=stdout or sys.stdout)
    else:
        with open(target, "w") as handle:
            handle.write(text + "\n")

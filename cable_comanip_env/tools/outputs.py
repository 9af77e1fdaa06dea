"""Output files of the command line: checked before a run, written as strict JSON after it.

A run that cannot write its results should fail before it starts, not after minutes of
rollouts: :func:`check_output_file`, :func:`check_output_dir` and :func:`prepare_video_dir`
raise a one-line ``ValueError`` for a missing, non-directory or unwritable folder. Writability
is tested by creating (and removing) a file in the folder, not with ``os.access``: as root,
``os.access`` says yes for ``/proc`` or a read-only mount, where nothing can be created.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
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
        ValueError: `path` is a directory, its folder is missing, not a directory or no file can
            be created in it, or the file exists and cannot be opened for writing.
    """
    target = Path(path)
    if str(path) == "" or target.is_dir():
        raise ValueError(f"{option} {short(path)} is a directory (or empty): give a file name")
    folder = target.parent
    _check_folder(folder, option, path)
    if target.exists():
        try:  # opened for appending and closed: the file is not changed (non-blocking: a FIFO fails, not hangs)
            os.close(os.open(target, os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK))
        except OSError as error:
            raise ValueError(f"{option} {short(path)}: the file exists and is not writable "
                             f"({error.strerror or error})") from None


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


def prepare_video_dir(path: Union[str, Path, None], option: str = "video_dir") -> Path:
    """The one folder policy of every command that writes videos: `path` is used if it is a
    folder where files can be created, and created (that folder alone) if it does not exist but
    its parent is such a folder. Anything else is refused, so a typo cannot create folders
    elsewhere (``--video /vidoes/run1`` with no ``/vidoes``).

    Args:
        path: the video folder.
        option: how to name it in messages (``--video``, ``video_dir``).

    Returns:
        The folder, existing.

    Raises:
        ValueError: empty, an existing file, a missing parent, or no file can be created there.
    """
    if path is None or str(path) == "":
        raise ValueError(f"{option} is empty: give a folder")
    target = Path(path)
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise ValueError(f"{option} {short(path)} exists and is not a directory")
        _check_folder(target, option, path)
        return target
    parent = target.parent
    if not parent.is_dir():
        raise ValueError(f"{option} {short(path)}: the folder {short(parent)} does not exist (only the last folder of "
                         f"{option} is created)")
    _check_folder(parent, option, path)
    try:
        target.mkdir()
    except OSError as error:
        raise ValueError(f"{option} {short(path)}: cannot create the folder ({error.strerror or error})") from None
    return target


def _check_folder(folder: Path, option: str, path: Union[str, Path]) -> None:
    """`folder` exists, is a folder, and a file can be created in it (tried, then removed).

    Raises:
        ValueError: naming `option` and `path`.
    """
    if not folder.exists():
        raise ValueError(f"{option} {short(path)}: the folder {short(folder)} does not exist")
    if not folder.is_dir():
        raise ValueError(f"{option} {short(path)}: {short(folder)} is not a folder")
    try:
        handle, probe = tempfile.mkstemp(prefix=".cable-comanip-write-check-", dir=folder)
    except OSError as error:
        raise ValueError(f"{option} {short(path)}: cannot create a file in the folder {short(folder)}, it is not "
                         f"writable ({error.strerror or error})") from None
    os.close(handle)
    os.unlink(probe)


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

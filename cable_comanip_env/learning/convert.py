"""Convert an old-format run directory (pickles) to the data-only format, once, for runs you trust.

::

    python -m cable_comanip_env.learning.convert RUN_DIR [RUN_DIR ...] [--remove-old]

For each directory (and its ``best/``), :func:`convert_run` loads the old files by unpickling
(``load_run(path, trust=True)``: only for files you trust), writes ``policy.pt`` and
``normalization.json``, then loads the new files the data-only way and checks that they act
exactly as the old model on a validation episode before anything is removed. ``metadata.json``
records the conversion (the old files' SHA-256, the converting package version and commit).
With ``--remove-old`` the old ``model.zip`` and ``vecnormalize.pkl`` are deleted.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from cable_comanip_env._version import __version__
from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.core.config import load_config
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.learning.policies import TrainedRun, load_run
from cable_comanip_env.learning.provenance import git_commit, package_versions
from cable_comanip_env.learning.run_format import (NORMALIZATION_FILE, PICKLE_FILES, POLICY_FILE, RUN_FORMAT,
                                                   read_metadata, run_format, save_policy)

#: The episode the converted policy must reproduce the old one's actions on (a validation seed).
CHECK_SEED = 5_000


def convert_run(path: Union[str, Path], remove_old: bool = False, check_steps: int = 500) -> Dict[str, Any]:
    """Convert the trusted old-format run directory `path` (and its ``best/``) in place.

    Args:
        path: the run directory (``model.zip``, optional ``vecnormalize.pkl``, ``train.yaml``,
            ``config.yaml``).
        remove_old: delete the pickled files once the new ones are checked.
        check_steps: env steps of the check episode (seed :data:`CHECK_SEED`) on which the new
            files must give exactly the old model's actions.

    Returns:
        The ``converted`` record written to ``metadata.json``.

    Raises:
        ValueError: `path` is not an old-format run (e.g. already converted), or the new files
            do not act as the old ones (they are removed again).
    """
    path = Path(path)
    if run_format(path) != "pickle":
        raise ValueError(f"{path} is not an old-format run directory (no {' / '.join(PICKLE_FILES)} without "
                         f"{POLICY_FILE}); nothing to convert")
    directories = [path] + ([path / "best"] if run_format(path / "best") == "pickle" else [])
    record: Dict[str, Any] = {"from": {}, "to": {}, "checked_env_steps": {}}
    try:
        for directory in directories:
            key = "run" if directory == path else "best"
            record["from"][key] = _digests(directory, PICKLE_FILES)
            old = load_run(directory, trust=True)
            normalizer = old.policy.normalizer
            save_policy(directory, old.policy.model.policy, normalizer)
            record["checked_env_steps"][key] = _check_same_actions(old, load_run(directory), check_steps)
            record["to"][key] = _digests(directory, (POLICY_FILE, NORMALIZATION_FILE))
    except BaseException:
        # All or nothing: a half-converted run would load as data-only with an unconverted best/.
        for directory in directories:
            for name in (POLICY_FILE, NORMALIZATION_FILE):
                (directory / name).unlink(missing_ok=True)
        raise
    record.update({"created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "by": f"cable_comanip_env {__version__}",
                   "git_commit": git_commit(), "versions": package_versions(), "removed_old_files": remove_old})
    meta_file = path / "metadata.json"
    meta = read_metadata(meta_file) if meta_file.is_file() else {}  # bounded, strict (core.config.read_json)
    meta["run_format"] = RUN_FORMAT
    meta["converted"] = record
    meta_file.write_text(json.dumps(jsonable(meta), indent=2, allow_nan=False) + "\n")
    if remove_old:
        for directory in directories:
            for name in PICKLE_FILES:
                (directory / name).unlink(missing_ok=True)
    return record


def _digests(directory: Path, names: Sequence[str]) -> Dict[str, str]:
    return {name: hashlib.sha256((directory / name).read_bytes()).hexdigest()
            for name in names if (directory / name).is_file()}


def _check_same_actions(old: TrainedRun, new: TrainedRun, steps: int) -> int:
    """Step one episode with the old policy; the new one must give the same actions at every step."""
    config = load_config(_config_file(old.path))
    env = CableComanipEnv(config)
    try:
        observations, _ = env.reset(seed=CHECK_SEED)
        act_old, act_new = old.policy_factory(env), new.policy_factory(env)
        taken = 0
        while env.agents and taken < steps:
            actions = act_old(observations)
            again = act_new(observations)
            for agent, action in actions.items():
                if not np.array_equal(np.asarray(action), np.asarray(again[agent])):
                    raise ValueError(f"{new.path}: the converted policy acts differently at step {taken} "
                                     f"({agent}: {np.asarray(again[agent])} instead of {np.asarray(action)})")
            observations, *_ = env.step(actions)
            taken += 1
        return taken
    finally:
        env.close()


def _config_file(path: Path) -> Path:
    return path / "config.yaml" if (path / "config.yaml").is_file() else path.parent / "config.yaml"


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cable_comanip_env.learning.convert", allow_abbrev=False,
                                     description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR", help="old-format run directories you trust")
    parser.add_argument("--remove-old", action="store_true", help="delete model.zip and vecnormalize.pkl afterwards")
    args = parser.parse_args(argv)
    failed: List[str] = []
    for run in args.runs:
        try:
            record = convert_run(run, remove_old=args.remove_old)
        except (OSError, ValueError) as error:
            print(f"{parser.prog}: error: {error}", file=sys.stderr)
            failed.append(run)
            continue
        steps = ", ".join(f"{k}: {v}" for k, v in record["checked_env_steps"].items())
        print(f"{run}: converted (same actions on {steps} env steps)"
              + ("; old files removed" if args.remove_old else ""))
    return 2 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

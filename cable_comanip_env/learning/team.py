"""Teams of per-robot learners: each robot flown by its own trained policy, no baseline anywhere.

A ``master-only`` run learned to fly the master next to the admittance slave, a ``slave-only``
run the slave next to the admittance master. A **team** puts the two learned robots together:
the master acts with the master-only policy from the master's own observation, the slave with
the slave-only policy from the slave's own, so the team is communication-less and has no
baseline inside (neither robot runs eq. 3). Residual per-robot runs may be members too; the
team then uses the baseline (its robots correct their own admittance commands).

A team directory holds ``team.yaml`` and one complete data-only run directory per robot::

    ppo-team-s0/
        team.yaml      # format, members (robot -> directory), where each member came from
        master/        # a master-only run (policy.pt, normalization.json, config.yaml, train.yaml, metadata.json)
        slave/         # a slave-only run

:func:`make_team` writes one from two run directories (either may be a validation-best
``best/``); :func:`load_team` loads one without unpickling anything, and refuses member paths
that leave the team directory. ``cable-comanip team`` is the command line.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Union

import numpy as np
import yaml

from cable_comanip_env.core.config import read_yaml
from cable_comanip_env.core.params import AGENTS, ConfigError
from cable_comanip_env.core.validation import quote
from cable_comanip_env.learning.policies import TrainedRun, load_run
from cable_comanip_env.learning.run_format import checkpoint_name, copy_run, run_file

__all__ = ["MEMBER_KINDS", "TEAM_FILE", "TEAM_FORMAT", "TrainedTeam", "is_team", "load_team", "make_team"]

#: The file that makes a directory a team.
TEAM_FILE = "team.yaml"
#: ``team.yaml``'s ``format`` (bumped when the layout changes).
TEAM_FORMAT = 1
#: Robot -> the learner kinds that fly it alone (a per-robot learner and its residual form).
MEMBER_KINDS: Dict[str, tuple] = {agent: (f"{agent}-only", f"residual-{agent}-only") for agent in AGENTS}


def is_team(path: Union[str, Path]) -> bool:
    """True when `path` is a team directory (it holds :data:`TEAM_FILE`)."""
    return (Path(path) / TEAM_FILE).is_file()


@dataclass
class TrainedTeam:
    """A loaded team: one trained run per robot.

    Attributes:
        path: the team directory.
        members: robot -> its loaded run (a per-robot learner of :data:`MEMBER_KINDS`).
        settings: ``team.yaml``.
    """

    path: Path
    members: Dict[str, TrainedRun]
    settings: Dict[str, Any]

    @property
    def algo(self) -> str:
        """The members' algorithm (one for the team: :func:`load_team` checks it)."""
        return self.members[AGENTS[0]].algo

    @property
    def label(self) -> str:
        """``<algo> team`` plus the directory name, for tables."""
        return f"{self.algo} team ({self.path.name})"

    @property
    def uses_baseline(self) -> bool:
        """True when a member is a residual learner (its robot corrects its admittance command)."""
        return any(run.env_kind.startswith("residual-") for run in self.members.values())

    def policy_factory(self, env: Any) -> Callable[[Mapping[str, np.ndarray]], Dict[str, np.ndarray]]:
        """:data:`~cable_comanip_env.analysis.rollout.PolicyFactory`: each robot acts from its own
        observation with its own member's policy (nothing else is read)."""
        actors = {agent: run.policy.robot_actor(env, agent) for agent, run in self.members.items()}
        return lambda observations: {agent: actor(observations[agent]) for agent, actor in actors.items()}


def _member_path(team: Path, name: Any, agent: str) -> Path:
    """The member directory `name` of `team`, which must be a plain relative path inside it (also
    after symlinks: :func:`~cable_comanip_env.learning.run_format.run_file`)."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{team / TEAM_FILE}: members.{agent} must be a directory name, got {quote(name, 40)}")
    relative = Path(name)
    if relative.is_absolute() or ".." in relative.parts:
        raise ConfigError(f"{team / TEAM_FILE}: members.{agent} {quote(name, 40)} leaves the team directory")
    try:
        member = run_file(team, name, directory=True)
    except ConfigError as error:
        raise ConfigError(f"{team / TEAM_FILE}: members.{agent}: {error}") from None
    return member if member is not None else team / relative


def load_team(path: Union[str, Path]) -> TrainedTeam:
    """Load a team directory (nothing is unpickled: members are data-only runs).

    Raises:
        FileNotFoundError: no ``team.yaml``, or a member that is not a run directory.
        ValueError: an invalid ``team.yaml`` (unknown keys or format, a robot missing, a member path
            outside the team, a symlink out of it) or a member of the wrong learner kind
            (``ConfigError`` is one).
    """
    team = Path(path)
    file = run_file(team, TEAM_FILE)
    if file is None:
        raise FileNotFoundError(f"{team} is not a team directory: {TEAM_FILE} is missing")
    settings = read_yaml(file)
    unknown = sorted(set(settings) - {"format", "members", "sources"})
    if unknown:
        raise ConfigError(f"{file}: unknown keys {unknown}; expected format, members, sources")
    if settings.get("format") != TEAM_FORMAT:
        raise ConfigError(f"{file}: format {quote(settings.get('format'), 20)} is not {TEAM_FORMAT}")
    members = settings.get("members")
    if not isinstance(members, dict) or sorted(members) != sorted(AGENTS):
        raise ConfigError(f"{file}: members must name one run per robot {list(AGENTS)}, got {quote(members, 60)}")
    runs = {agent: load_run(_member_path(team, members[agent], agent)) for agent in AGENTS}
    _check_members(runs, str(file))
    return TrainedTeam(team, runs, settings)


def _check_members(runs: Mapping[str, TrainedRun], where: str) -> None:
    """Each robot's run is a learner of that robot, and both used one algorithm.

    Raises:
        ConfigError: a member of the wrong learner kind, or two algorithms.
    """
    for agent, run in runs.items():
        if run.env_kind not in MEMBER_KINDS[agent]:
            raise ConfigError(f"{where}: the {agent} member ({run.path}) is a {quote(run.env_kind, 30)} run; a "
                              f"team's {agent} must be one of {list(MEMBER_KINDS[agent])}")
    algos = {run.algo for run in runs.values()}
    if len(algos) != 1:
        raise ConfigError(f"{where}: the members were trained with different algorithms {sorted(algos)}")


def make_team(master: Union[str, Path], slave: Union[str, Path], out: Union[str, Path]) -> TrainedTeam:
    """Write a team directory `out` from a master-only and a slave-only run directory.

    Each member is copied into `out` as a complete run (a ``best/`` checkpoint gets the files of
    the run above it), so the team is self-contained and small enough to ship.

    Raises:
        FileExistsError: `out` exists (nothing is overwritten).
        FileNotFoundError / ValueError: a member that is not a run of the right kind (nothing is written).
    """
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new team directory")
    sources = {"master": Path(master), "slave": Path(slave)}
    loaded = {agent: load_run(path) for agent, path in sources.items()}
    _check_members(loaded, f"team {out}")
    try:
        out.mkdir(parents=True)
        for agent, source in sources.items():
            copy_run(source, out / agent)
        team_settings = {
            "format": TEAM_FORMAT,
            "members": {agent: agent for agent in sources},
            "sources": {agent: {"run": str(path.resolve()), "checkpoint": checkpoint_name(path),
                                "learner": loaded[agent].env_kind, "seed": loaded[agent].settings.get("seed")}
                        for agent, path in sources.items()},
        }
        (out / TEAM_FILE).write_text(yaml.safe_dump(team_settings, sort_keys=False), encoding="utf-8")
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)  # a half-written team is worse than none
        raise
    return load_team(out)


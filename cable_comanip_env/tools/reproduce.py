"""Reproduce the paper's eight experiments (Tognon et al., RA-L 2018 and its technical report), and two beyond it.

:func:`run_experiment` runs one experiment with the paper's admittance baseline on the ideal
robots (``double_integrator``) or the quadrotors (``quadrotor``) and returns an
:class:`~cable_comanip_env.tools.experiments.base.ExperimentResult`: ``.table()`` (the table
behind the paper's figure and verdicts against its claims), ``.to_dict()`` (JSON-able) and
``.plot(path)`` (the figure). ``cable-comanip reproduce`` is its command line.

    >>> from cable_comanip_env.tools.reproduce import EXPERIMENTS, run_experiment
    >>> sorted(EXPERIMENTS)[:2]
    ['anchor_sensitivity', 'convergence_time']
    >>> result = run_experiment("thrust_cost", quick=True)
    >>> result.rows[0]["delta"]
    0.0

Units: SI (m, s, N); radians in every field, degrees in tables and plots only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Tuple, Union

from cable_comanip_env.core.params import RobotModelName
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.rendering import DEFAULT_HEIGHT, DEFAULT_WIDTH
from cable_comanip_env.tools.experiments import delay, regulation, sensitivity, team_size, thrust, transport
from cable_comanip_env.tools.experiments.base import ExperimentResult, overriding_scenario, recording_videos
from cable_comanip_env.tools.formatting import short
from cable_comanip_env.tools.video import DEFAULT_VIDEO_FPS

__all__ = ["EXPERIMENTS", "ROBOT_MODELS", "Experiment", "ExperimentResult", "format_list", "robot_model_problem",
           "run_experiment"]

#: The robot models an experiment can fly.
ROBOT_MODELS = tuple(model.value for model in RobotModelName)


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments.

    Attributes:
        name: its command-line name.
        source: the paper's figure or section.
        summary: one line: the set-up and the claim.
        run: ``(robot_model, quick, progress) -> ExperimentResult``; with ``reading=NAME`` too
            when the experiment has readings.
        readings: the readings of the paper's ambiguous text the experiment can run
            (``reproduce --reading NAME``), the default first; empty: none to choose.
    """

    name: str
    source: str
    summary: str
    run: Callable[..., ExperimentResult]
    readings: Tuple[str, ...] = ()


EXPERIMENTS: Dict[str, Experiment] = {e.name: e for e in (
    Experiment("regulation", "RA-L Figs 5-6", "t_L = 1.5, 0, -1 N from several starts: converges / "
               "start-dependent attitude / never (Q-)", regulation.run),
    Experiment("transport", "TR Figs 4-5", "30 s and 4 s quintic transports, t_L = 1.5, 0, -1 N: with t_L > 0 "
               "the load stops at the pose, tracking bounded", transport.run_transport),
    Experiment("noise", "TR VI-A", "the 4 s transport with measurement noise: still reaches the pose, "
               "small oscillations", transport.run_noise),
    Experiment("uncertainty", "TR VI-B", "noise, wrong rest length/mass beliefs, other plant anchors: stable, "
               "settles near the pose", transport.run_uncertainty),
    Experiment("mass_sensitivity", "RA-L VI-C, Fig 8", "steady errors vs the believed load mass Dm m_L: "
               "grow with |Dm - 1|, stable beyond 25 %", sensitivity.run_mass),
    Experiment("anchor_sensitivity", "RA-L VI-D, Fig 9", "steady errors vs believed anchors moved by Db |Lb_1|: "
               "grow with Db, stable at 0.5", sensitivity.run_anchor, tuple(sensitivity.ANCHOR_READINGS)),
    Experiment("convergence_time", "RA-L VII-A, Fig 10", "convergence time vs t_L: falls to ~0.7 N, then rises",
               sensitivity.run_convergence, tuple(sensitivity.CONVERGENCE_READINGS)),
    Experiment("thrust_cost", "RA-L VII-B, Fig 11", "relative extra thrust vs t_L: below 0.5 % at 1 N",
               thrust.run),
    Experiment("n_robots", "beyond the paper", "teams of 2-6 robots under a beam, a plate or a point, t from -1.5 "
               "to 3 N: stretching converges, compressing turns the load over", team_size.run),
    Experiment("delay_margin", "beyond the paper", "t_L = 1.5 N regulation vs actuation lag, observation delay and "
               "(quadrotor) motor time constant: the gains tolerate about 40 ms; the linearised loop's margin beside",
               delay.run),
)}


def format_list() -> str:
    """The experiments, one line each (``reproduce --list``)."""
    width = max(len(name) for name in EXPERIMENTS)
    return "\n".join(f"{e.name.ljust(width)}  [{e.source}] {e.summary}"
                     + (f" (--reading {' | '.join(e.readings)}, default {e.readings[0]})" if e.readings else "")
                     for e in EXPERIMENTS.values())


def robot_model_problem(robot_model: str) -> Optional[str]:
    """Why `robot_model` cannot fly the experiments here (None if it can).

    Builds the default scenario with it and runs one step: a model that is not finished (e.g.
    the quadrotor while it is being wired) fails there, in well under a second.
    """
    try:
        env = CableComanipEnv(robot_model=robot_model, time_limit=0.1)
        try:
            env.reset(seed=0)
            env.step({agent: [0.0, 0.0, 0.0] for agent in env.agents})
        finally:
            env.close()
    except (ValueError, NotImplementedError, RuntimeError) as error:
        return f"the {robot_model} model does not run yet ({type(error).__name__}: {str(error)[:120]})"
    return None


def run_experiment(name: str, robot_model: str = "double_integrator", quick: bool = False,
                   progress: bool = False, video_dir: Optional[Union[str, Path]] = None,
                   video_camera: Optional[str] = None, video_fps: float = DEFAULT_VIDEO_FPS,
                   video_width: int = DEFAULT_WIDTH, video_height: int = DEFAULT_HEIGHT,
                   overrides: Optional[Mapping[str, Any]] = None, reading: Optional[str] = None) -> ExperimentResult:
    """Run one of the paper's experiments with the admittance baseline.

    Args:
        name: one of :data:`EXPERIMENTS`.
        robot_model: one of :data:`ROBOT_MODELS`.
        quick: a reduced sweep (fewer cases, seeds and seconds) for smoke tests; the verdicts
            that need the whole sweep are then INCONCLUSIVE.
        progress: show a progress bar on stderr (none if tqdm is missing or stderr is no terminal).
        video_dir: write one mp4 per episode there (needs the ``video`` extra), named after the
            experiment's case and seed; the folder is created if its parent exists, and refused
            otherwise (:func:`~cable_comanip_env.tools.outputs.prepare_video_dir`), before any episode.
        video_camera: the videos' camera (default the tracking camera).
        video_fps: the videos' frames per second of simulated time (every ``k``-th state drawn).
        video_width, video_height: the videos' frame size [pixels] (even).
        overrides: scenario overrides for every case, env keyword form (``reproduce --set``: e.g.
            ``{"robots__slave__thrust_to_weight": 1.65}``); a case's swept settings win over an
            override of the same field. Recorded in the result's ``settings["overrides"]`` and notes.
        reading: which reading of the paper's ambiguous text to run (``reproduce --reading``), one
            of the experiment's :attr:`Experiment.readings`; None: its default (the first). Recorded
            in the result's ``settings["reading"]`` and notes.

    Returns:
        The result; ``skipped`` holds the reason when the robot model does not run yet.

    Raises:
        ValueError: an unknown experiment or robot model, `quick`/`progress` not a bool, a
            reading the experiment does not have, bad video settings or a refused video folder
            (nothing is run).
    """
    if not isinstance(name, str) or name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {short(name)}; expected one of {', '.join(EXPERIMENTS)}")
    if not isinstance(robot_model, str) or robot_model not in ROBOT_MODELS:
        raise ValueError(f"robot_model={short(robot_model)}: expected one of {', '.join(ROBOT_MODELS)}")
    for flag, value in (("quick", quick), ("progress", progress)):
        if not isinstance(value, bool):
            raise ValueError(f"{flag}={short(value)}: expected True or False")
    overrides = dict(overrides or {})
    if "robot_model" in overrides:
        raise ValueError("overrides: the robots' model is robot_model=, not an override")
    experiment = EXPERIMENTS[name]
    if reading is not None and (not isinstance(reading, str) or reading not in experiment.readings):
        raise ValueError(f"reading={short(reading)}: {name} has "
                         + (f"the readings {', '.join(experiment.readings)}" if experiment.readings else "no readings"))
    chosen = {"reading": reading or experiment.readings[0]} if experiment.readings else {}
    with recording_videos(video_dir, video_camera, video_fps, video_width, video_height), \
            overriding_scenario(overrides):  # videos checked first
        problem = robot_model_problem(robot_model)
        if problem is not None:
            return ExperimentResult(name, experiment.source, robot_model, quick, skipped=problem,
                                    settings=dict(chosen))
        result = experiment.run(robot_model, quick, progress, **chosen)
    if overrides:
        result.settings["overrides"] = overrides
        result.notes.append("scenario overrides for every case: "
                            + ", ".join(f"{key.replace('__', '.')}={value!r}" for key, value in overrides.items()))
    return result

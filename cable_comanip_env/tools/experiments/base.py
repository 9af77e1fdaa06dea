"""What every experiment shares: the result type, one episode runner, steady-state read-outs, the set-ups.

An experiment runs the paper's admittance baseline (``baselines.AdmittancePolicy``) through
:func:`cable_comanip_env.analysis.rollout.rollout` once per case and returns an
:class:`ExperimentResult`: the table behind the paper's figure (one row per case), verdicts
against the paper's claims and the curves of the figure (:class:`Panel`).

Units: SI (m, s, N); angles in radians in every field and JSON value, degrees in tables and
plots only (the headers say so).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.analysis.episode import EpisodeResult
from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.analysis.metrics import convergence_time
from cable_comanip_env.analysis.rollout import admittance_policy_factory, rollout
from cable_comanip_env.core.frames import attitude_error, pitch_yaw_error, rotation_from_rpy
from cable_comanip_env.core.statics import Equilibrium, plant_equilibrium_under
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.envs.rendering import DEFAULT_HEIGHT, DEFAULT_WIDTH
from cable_comanip_env.tools.formatting import align
from cable_comanip_env.tools.outputs import prepare_video_dir
from cable_comanip_env.tools.plots import pyplot
from cable_comanip_env.tools.progress import EpisodeProgress
from cable_comanip_env.tools.video import DEFAULT_VIDEO_FPS, EpisodeVideos, check_video_settings

#: The paper's success tolerances (VII-A): 0.02 m on the position, 5 deg on the attitude.
POSITION_TOLERANCE = 0.02
ATTITUDE_TOLERANCE = math.radians(5.0)
#: A panel's legend takes two columns past this many entries (the transport's 6 runs x 2 curves).
LEGEND_ROWS = 8
#: The last stretch of an episode over which the steady values are read [s].
STEADY_WINDOW = 5.0
#: A settled run agrees with the closed-form rest state within these [m, rad].
THEORY_POSITION_TOLERANCE = 1e-3
THEORY_ATTITUDE_TOLERANCE = math.radians(0.1)
#: A run counts as settled when its errors vary less than this over the steady window.
SETTLED_POSITION_SPREAD = 2e-3   # m
SETTLED_ATTITUDE_SPREAD = math.radians(0.2)

#: VI-C/VI-D/VII-A: start p_L = [0.5, 0.5, 1] m, pitch pi/8, yaw pi/10; target the same
#: position, pitch pi/9, yaw pi/8 (roll 0 both); t_L = 1.5 N unless swept; 80 s (a 20 % mass error
#: still drifts by centimetres at 40 s).
SENSITIVITY_SETUP: Dict[str, Any] = {
    "start_position": (0.5, 0.5, 1.0), "start_rpy": (0.0, math.pi / 8, math.pi / 10),
    "target_position": (0.5, 0.5, 1.0), "target_rpy": (0.0, math.pi / 9, math.pi / 8),
    "internal_force": 1.5, "time_limit": 80.0,
}
#: Table I's nominal anchors Lb_i [m], load frame.
NOMINAL_ANCHORS = {"master": (0.433, 0.0, 0.0), "slave": (-0.433, 0.0, 0.0)}
#: VI-A: noise std on the robots' measured position [m], velocity [m/s] and cable force [N].
PAPER_NOISE = {"position": 0.005, "velocity": 0.01, "force": 0.01}


# ---------------------------------------------------------------------------- result
@dataclass
class Verdict:
    """One claim of the paper checked against the runs.

    Attributes:
        claim: what the paper says, in words.
        matches: True / False, None when the runs cannot decide (e.g. a reduced sweep).
        detail: the numbers behind the verdict.
    """

    claim: str
    matches: Optional[bool]
    detail: str

    @property
    def text(self) -> str:
        """``MATCHES``, ``DOES NOT MATCH`` or ``INCONCLUSIVE``."""
        return {True: "MATCHES", False: "DOES NOT MATCH", None: "INCONCLUSIVE"}[self.matches]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able."""
        return {"claim": self.claim, "matches": self.matches, "verdict": self.text, "detail": self.detail}


@dataclass
class Column:
    """A table column: the row key, the header, and how a value is shown.

    Attributes:
        key: the row dict's key (the JSON holds the raw value under it).
        header: the printed header, with its unit.
        show: value -> text (None shows as ``-``).
    """

    key: str
    header: str
    show: Callable[[Any], str]


def number(pattern: str, scale: float = 1.0) -> Callable[[Any], str]:
    """A formatter: ``pattern.format(value * scale)``, ``-`` for None, ``nan`` for a non-finite value."""
    def show(value: Any) -> str:
        if value is None:
            return "-"
        if isinstance(value, bool):
            return "yes" if value else "no"
        if isinstance(value, str):
            return value
        value = float(value) * scale
        return pattern.format(value) if math.isfinite(value) else "nan"
    return show


DEG = 180.0 / math.pi


@dataclass
class Series:
    """One curve of a figure panel: x and y values (same length), a legend label (None: none), a
    matplotlib format string and colour."""

    label: Optional[str]
    x: np.ndarray
    y: np.ndarray
    style: str = "-"
    color: Optional[str] = None


@dataclass
class Panel:
    """One axes of an experiment's figure.

    Attributes:
        xlabel, ylabel: axis labels with units.
        series: the curves.
        log: log y axis.
        hlines: (y, label) dashed horizontal lines (tolerances, the paper's thresholds).
        ymin: the y axis' lower end (None: matplotlib's choice), e.g. to keep a log axis off the
            exact zeros of the first samples.
    """

    xlabel: str
    ylabel: str
    series: List[Series] = field(default_factory=list)
    log: bool = False
    hlines: List[Tuple[float, str]] = field(default_factory=list)
    ymin: Optional[float] = None


@dataclass
class ExperimentResult:
    """The outcome of one experiment: the table behind the paper's figure, verdicts, the figure's curves.

    Attributes:
        name: the experiment's name (``mass_sensitivity``).
        title: the paper's figure or section it reproduces.
        robot_model: ``double_integrator`` or ``quadrotor``.
        quick: a reduced sweep (smoke test), not the paper's.
        columns: the table's columns.
        rows: one dict per case (raw values: SI units, radians).
        verdicts: the paper's claims checked.
        notes: how the paper's text was read where it is ambiguous, and the set-up.
        settings: the set-up as JSON-able values (overrides of every case, sweep values).
        panels: the figure (sweep or time curves).
        skipped: why the experiment did not run (e.g. the robot model is not available), or None.
    """

    name: str
    title: str
    robot_model: str
    quick: bool
    columns: List[Column] = field(default_factory=list)
    rows: List[Dict[str, Any]] = field(default_factory=list)
    verdicts: List[Verdict] = field(default_factory=list)
    notes: List[str] = field(default_factory=list)
    settings: Dict[str, Any] = field(default_factory=dict)
    panels: List[Panel] = field(default_factory=list)
    skipped: Optional[str] = None

    def column(self, key: str) -> List[Any]:
        """The raw values of one column, in row order."""
        return [row.get(key) for row in self.rows]

    def table(self) -> str:
        """The table, the verdicts and the notes as plain text."""
        heading = f"{self.name}: {self.title} [{self.robot_model}{', quick' if self.quick else ''}]"
        if self.skipped is not None:
            return f"{heading}\nSKIPPED: {self.skipped}"
        lines = [heading]
        if self.rows:
            header = [c.header for c in self.columns]
            body = [[c.show(row.get(c.key)) for c in self.columns] for row in self.rows]
            lines.append(align([header, None, *body]))
        for verdict in self.verdicts:
            lines.append(f"{verdict.text}: {verdict.claim} ({verdict.detail})")
        lines.extend(f"note: {note}" for note in self.notes)
        return "\n".join(lines)

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able: everything but the figure's curves (non-finite numbers become None)."""
        return jsonable({
            "name": self.name, "title": self.title, "robot_model": self.robot_model, "quick": self.quick,
            "skipped": self.skipped, "settings": self.settings,
            "columns": {c.key: c.header for c in self.columns}, "rows": self.rows,
            "verdicts": [v.to_dict() for v in self.verdicts], "notes": self.notes,
        })

    def plot(self, path: Union[str, Path]) -> Path:
        """Save the experiment's figure (:meth:`figure`; the format follows the suffix).

        Raises:
            ImportError: matplotlib is not installed (message: how to install it).
            ValueError: the experiment was skipped or has nothing to draw.
        """
        figure = self.figure()
        out = Path(path)
        try:
            figure.savefig(out, dpi=100)
        finally:
            pyplot().close(figure)
        return out

    def figure(self) -> Any:
        """The experiment's matplotlib figure (900 x 500 px at dpi 100), one axes per panel, every
        curve and tolerance line in its axes' legend; the caller closes it.

        Raises:
            ImportError: matplotlib is not installed (message: how to install it).
            ValueError: the experiment was skipped or has nothing to draw.
        """
        if self.skipped is not None or not self.panels:
            raise ValueError(f"{self.name}: nothing to plot ({self.skipped or 'no curves'})")
        plt = pyplot()
        figure, axes = plt.subplots(1, len(self.panels), figsize=(9.0, 5.0), squeeze=False)
        for axis, panel in zip(axes[0], self.panels):
            for series in panel.series:
                y = np.maximum(series.y, 1e-6) if panel.log else series.y  # an exact zero vanishes on a log axis
                colour = {} if series.color is None else {"color": series.color}
                axis.plot(series.x, y, series.style, lw=1.2, ms=4, label=series.label, **colour)
            for index, (value, label) in enumerate(panel.hlines):  # the first black dashed, the rest red dotted
                axis.axhline(value, color="k" if index == 0 else "C3", ls="--" if index == 0 else ":", lw=0.9,
                             label=label)
            if panel.log:
                axis.set_yscale("log")
            if panel.ymin is not None:
                axis.set_ylim(bottom=panel.ymin)
            axis.set_xlabel(panel.xlabel)
            axis.set_ylabel(panel.ylabel)
            axis.grid(True, which="both", alpha=0.3)
            labelled = sum(1 for series in panel.series if series.label) + len(panel.hlines)
            axis.legend(fontsize="xx-small" if labelled > LEGEND_ROWS else "x-small", loc="best",
                        ncol=2 if labelled > LEGEND_ROWS else 1, columnspacing=0.8, handlelength=1.5)
        figure.suptitle(f"{self.title} [{self.robot_model}]", fontsize="medium")
        figure.tight_layout()
        return figure


# ---------------------------------------------------------------------------- running
class InfoTap:
    """The parallel env with a record of the per-step infos :func:`rollout` does not keep.

    Records the reference errors (to the moving reference) and each robot's ``thrust`` [N]; a
    value missing from the infos is recorded as NaN (as :func:`rollout` does).
    """

    def __init__(self, env: CableComanipEnv) -> None:
        self.env = env
        self.reference_position_error: List[float] = []
        self.reference_attitude_error: List[float] = []
        self.thrust: List[Tuple[float, ...]] = []

    @property
    def unwrapped(self) -> CableComanipEnv:
        """The env itself (rollout reads its config)."""
        return self.env

    @property
    def agents(self) -> List[str]:
        """The env's live agents."""
        return self.env.agents

    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None) -> Tuple[Any, Any]:
        """``env.reset``, recording the first sample."""
        for column in (self.reference_position_error, self.reference_attitude_error, self.thrust):
            column.clear()
        observations, infos = self.env.reset(seed=seed, options=options)
        self._record(infos)
        return observations, infos

    def step(self, actions: Mapping[str, Any]) -> Tuple[Any, ...]:
        """``env.step``, recording the sample."""
        out = self.env.step(actions)
        self._record(out[4])
        return out

    def _record(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        team = self.env.possible_agents
        shared = infos[team[0]]
        self.reference_position_error.append(float(shared.get("reference_position_error", math.nan)))
        self.reference_attitude_error.append(float(shared.get("reference_attitude_error", math.nan)))
        self.thrust.append(tuple(float(infos[a].get("thrust", math.nan)) for a in team))


def closed_form_errors(env: CableComanipEnv, commanded: Optional[Equilibrium] = None) -> Dict[str, float]:
    """Where the plant comes to rest under the controller's (wrong) model, in closed form.

    :func:`cable_comanip_env.core.statics.plant_equilibrium_under` (ideal robots, no noise or
    disturbance) for the task's target pose and t_L; `commanded`: under these commands instead of
    Theorem 1's from the controller's model.

    Returns:
        ``e_p_theory`` [m], ``e_a_theory`` (pitch + yaw) and ``e_axis_theory`` (beam axis) [rad]
        of that rest state to the target.
    """
    config = env.config
    rest = plant_equilibrium_under(config, commanded=commanded)
    target = rotation_from_rpy(config.task.target_rpy)
    return {"e_p_theory": float(np.linalg.norm(rest.load_position - np.asarray(config.task.target_position))),
            "e_a_theory": pitch_yaw_error(rest.load_rotation, target),
            "e_axis_theory": attitude_error(rest.load_rotation, target)}


def theory_verdict(rows: Sequence[Mapping[str, Any]], label: Callable[[Mapping[str, Any]], str]) -> Verdict:
    """The settled rows' steady errors against the closed form (:func:`closed_form_errors`)."""
    settled = [row for row in rows if row["settled"]]
    worst_p = max((abs(row["e_p"] - row["e_p_theory"]) for row in settled), default=math.nan)
    worst_a = max((abs(row["e_a"] - row["e_a_theory"]) for row in settled), default=math.nan)
    matches = (bool(settled) and worst_p < THEORY_POSITION_TOLERANCE and worst_a < THEORY_ATTITUDE_TOLERANCE)
    return Verdict(
        f"(ours) the settled runs rest where the closed form puts them (within "
        f"{1000 * THEORY_POSITION_TOLERANCE:g} mm, {math.degrees(THEORY_ATTITUDE_TOLERANCE):g} deg)",
        matches if settled else None,
        f"{len(settled)}/{len(rows)} settled; largest differences {worst_p:.2e} m, {math.degrees(worst_a):.2e} deg"
        + ("" if len(settled) == len(rows) else
           "; not settled: " + ", ".join(label(row) for row in rows if not row["settled"])))


@dataclass
class Run:
    """One episode of an experiment: its case parameters, the rollout's result and the extra record.

    Attributes:
        params: the case's swept values (``{"internal_force": 1.5}``).
        episode: the :func:`rollout` result (trace of the errors, final values).
        reference_position_error, reference_attitude_error: per sample, to the moving reference
            [m, rad] (equal to the final errors when the reference does not move).
        thrust: per sample and robot [N], shape (n + 1, 2).
    """

    params: Dict[str, Any]
    episode: EpisodeResult
    reference_position_error: np.ndarray
    reference_attitude_error: np.ndarray
    thrust: np.ndarray

    @property
    def time(self) -> np.ndarray:
        """Sample times [s]."""
        return self.episode.trace.time

    @property
    def terminated(self) -> bool:
        """The env ended the episode early (a limit broken: unstable)."""
        return self.episode.termination_reason is not None

    def window(self, seconds: float = STEADY_WINDOW) -> np.ndarray:
        """Mask of the samples in the last `seconds` of the episode."""
        return self.time >= self.time[-1] - seconds

    def steady(self) -> Dict[str, Any]:
        """Steady-state read-outs over the last :data:`STEADY_WINDOW` seconds.

        Returns:
            ``e_p`` final |p_L - p̄_L| [m], ``e_a`` final |dpitch| + |dyaw| [rad] (the paper's
            Figs 8-10 attitude error), ``e_axis`` final angle between beam axes [rad],
            ``e_p_mean``/``e_a_mean`` their means over the window, ``e_p_spread``/``e_a_spread``
            max - min over the window, ``settled`` (not terminated and both spreads below
            :data:`SETTLED_POSITION_SPREAD`/:data:`SETTLED_ATTITUDE_SPREAD`), ``terminated``
            (the reason or None), ``time`` the episode's end [s].
        """
        trace = self.episode.trace
        mask = self.window()
        position, attitude = trace.position_error[mask], trace.pitch_yaw_error[mask]
        spread_p = float(np.ptp(position))
        spread_a = float(np.ptp(attitude))
        return {
            "e_p": float(trace.position_error[-1]), "e_a": float(trace.pitch_yaw_error[-1]),
            "e_axis": float(trace.attitude_error[-1]),
            "e_p_mean": float(np.mean(position)), "e_a_mean": float(np.mean(attitude)),
            "e_p_spread": spread_p, "e_a_spread": spread_a,
            "settled": (not self.terminated and spread_p < SETTLED_POSITION_SPREAD
                        and spread_a < SETTLED_ATTITUDE_SPREAD),
            "terminated": self.episode.termination_reason, "time": float(self.time[-1]),
        }

    def convergence_times(self) -> Dict[str, Optional[float]]:
        """The paper's t_cp, t_ca (VII-A) and both readings of t_c [s] (None: never settles).

        t_cp is the time after which e_p stays below 0.02 m, t_ca the time after which the
        pitch-plus-yaw error e_a stays below 5 deg; ``t_c_max`` = max(t_cp, t_ca) (both converged,
        our reading), ``t_c_min`` = min(t_cp, t_ca) (the text's literal "min"). None if either is None.
        """
        trace = self.episode.trace
        never = np.zeros_like(trace.time)  # an error that is always inside its tolerance
        t_cp = convergence_time(trace.time, trace.position_error, never, POSITION_TOLERANCE, 1.0)
        t_ca = convergence_time(trace.time, never, trace.pitch_yaw_error, 1.0, ATTITUDE_TOLERANCE)
        both = None if t_cp is None or t_ca is None else (t_cp, t_ca)
        return {"t_cp": t_cp, "t_ca": t_ca, "t_c_max": max(both) if both else None,
                "t_c_min": min(both) if both else None}


@dataclass(frozen=True)
class VideoRequest:
    """Where and how :func:`recording_videos` records: the folder, camera, frame rate and size."""

    directory: Path
    camera: Optional[str] = None
    fps: float = DEFAULT_VIDEO_FPS
    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT


#: The request while :func:`recording_videos` is active: every episode the experiments run is then
#: written as an mp4 (``reproduce NAME --video DIR``).
_VIDEOS: contextvars.ContextVar[Optional[VideoRequest]] = contextvars.ContextVar("reproduce_videos", default=None)


@contextlib.contextmanager
def recording_videos(directory: Union[str, Path, None], camera: Optional[str] = None,
                     fps: float = DEFAULT_VIDEO_FPS, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT):
    """Within the block, every episode of an experiment is written into `directory` (None: no
    videos), one mp4 per episode named after its case and seed, at `fps` frames per second of
    simulated time and `width` x `height` pixels.

    The settings are checked and the folder prepared (created if its parent exists:
    :func:`~cable_comanip_env.tools.outputs.prepare_video_dir`) on entry, before any episode.

    Raises:
        ValueError: bad settings or a refused folder.
    """
    request = None
    if directory is not None:
        check_video_settings(fps, width, height)
        request = VideoRequest(prepare_video_dir(directory, "video_dir"), camera, float(fps), width, height)
    token = _VIDEOS.set(request)
    try:
        yield
    finally:
        _VIDEOS.reset(token)


def video_request() -> Optional[VideoRequest]:
    """The active :func:`recording_videos` request, or None."""
    return _VIDEOS.get()


#: Scenario overrides every env of an experiment gets while :func:`overriding_scenario` is active
#: (``reproduce NAME --set KEY=VALUE``), env keyword form (``robots__slave__thrust_to_weight``).
_OVERRIDES: contextvars.ContextVar[Dict[str, Any]] = contextvars.ContextVar("reproduce_overrides", default={})


@contextlib.contextmanager
def overriding_scenario(overrides: Optional[Mapping[str, Any]]):
    """Within the block, every env an experiment builds gets `overrides` (env keyword form) before
    the case's own: a case's swept settings win over an override of the same field."""
    token = _OVERRIDES.set(dict(overrides or {}))
    try:
        yield
    finally:
        _OVERRIDES.reset(token)


def _case_name(name: str, params: Mapping[str, Any]) -> str:
    return "_".join([name] + [f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}" for k, v in params.items()])


class Runner:
    """Builds every case's env up front (a bad set-up fails before any episode), then runs them.

    Args:
        scenario: shipped scenario name or YAML path.
        robot_model: the robots' model (``double_integrator`` or ``quadrotor``).
        cases: (params, overrides) per case: the swept values and the env overrides of the case.
        progress: show a progress bar.
        name: the bar's description.
        seeds: reset seeds run for every case (one episode each).
        commands: env -> the commands the controller flies instead of the task's (Theorem 1's from
            its model), an :class:`~cable_comanip_env.core.statics.Equilibrium` whose
            ``forcing_inputs`` replace every robot's ``forcing_input`` block of its observation
            (:func:`commanding`); None: the task's. The closed form (:meth:`theory`) uses them too.
    """

    def __init__(self, scenario: str, robot_model: str, cases: Sequence[Tuple[Dict[str, Any], Dict[str, Any]]],
                 progress: bool, name: str, seeds: Sequence[int] = (0,),
                 commands: Optional[Callable[[CableComanipEnv], Equilibrium]] = None) -> None:
        self.name = name
        self.seeds = list(seeds)
        self.commands = commands
        common = _OVERRIDES.get()
        self.cases = [(params, CableComanipEnv(scenario, robot_model=robot_model, **{**common, **overrides}))
                      for params, overrides in cases]
        self.bar = EpisodeProgress(len(self.cases) * len(self.seeds), progress, name)
        self._commanded = [None if commands is None else commands(env) for _, env in self.cases]

    def theory(self) -> List[Dict[str, float]]:
        """:func:`closed_form_errors` of every case (under its commands), in order."""
        return [closed_form_errors(env, commanded) for (_, env), commanded in zip(self.cases, self._commanded)]

    def run(self) -> List[Run]:
        """One episode per case and seed, in order; the envs are closed afterwards."""
        runs: List[Run] = []
        try:
            request = video_request()
            for (params, env), commanded in zip(self.cases, self._commanded):
                base = admittance_policy_factory if commanded is None else commanding(commanded)
                videos = (None if request is None else
                          EpisodeVideos(env, request.directory, _case_name(self.name, params),
                                        [f"seed{seed}" for seed in self.seeds], camera=request.camera,
                                        fps=request.fps, width=request.width, height=request.height))
                try:
                    for seed in self.seeds:
                        tap = InfoTap(env)
                        factory = base if videos is None else videos.policy_factory(base)
                        episode = rollout(tap, factory(env), seed, label=str(seed))
                        if videos is not None:
                            videos.end_episode()
                        runs.append(Run({**params, "seed": seed}, episode,
                                        np.array(tap.reference_position_error), np.array(tap.reference_attitude_error),
                                        np.array(tap.thrust, dtype=float).reshape(-1, env.config.num_robots)))
                        self.bar.done(" ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                               for k, v in params.items()))
                finally:  # an interrupted episode leaves no file under its name
                    if videos is not None:
                        videos.close()
        finally:
            self.bar.close()
            for _, env in self.cases:
                env.close()
        return runs


def commanding(commanded: Equilibrium) -> Callable[[Any], Any]:
    """A policy factory: the admittance baseline fed `commanded`'s forcing inputs pi_Ai [N] in
    place of the ``forcing_input`` block of each robot's observation (the commands the controller
    computed before the mission some other way than the task's; nothing else is changed)."""
    def factory(env: Any) -> Any:
        policy = admittance_policy_factory(env)
        unwrapped = getattr(env, "unwrapped", env)
        agents = list(unwrapped.config.agents)
        blocks = {agent: unwrapped.observation_layout(agent)["forcing_input"] for agent in agents}
        inputs = {agent: np.asarray(commanded.forcing_inputs[i], dtype=float) for i, agent in enumerate(agents)}

        def act(observations: Mapping[str, Any]) -> Any:
            fed = {}
            for agent, observation in observations.items():
                row = np.array(observation, dtype=float)
                row[blocks[agent]] = inputs[agent]
                fed[agent] = row
            return policy(fed)
        return act
    return factory


def increasing(values: Sequence[float], tolerance: float = 0.0) -> bool:
    """Every value at least the one before minus `tolerance` (non-decreasing up to noise)."""
    return all(b >= a - tolerance for a, b in zip(values, values[1:]))

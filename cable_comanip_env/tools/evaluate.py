"""Evaluate the admittance baseline (or any policy) over internal forces and seeds, and check Theorem 3.

:func:`evaluate_cases` runs a scenario for several internal forces t_L and seeds, one
:func:`~cable_comanip_env.analysis.rollout.rollout` per episode, and returns one
:class:`CaseResult` per force; :func:`format_case_table`, :func:`format_report`,
:func:`results_to_dict` and :func:`plot_cases` present the results. :func:`theorem3_check`
compares a case with what Theorem 3 of Tognon et al. (RA-L 2018) predicts for the baseline.
The rollout, the episode data and the metrics live in :mod:`cable_comanip_env.analysis` and
are re-exported here under their old names.

Units: SI (m, s, N); angles are radians in every field and JSON value, degrees only in
printed tables and plots (columns say so).

    >>> from cable_comanip_env.tools.evaluate import evaluate_cases, format_case_table
    >>> cases = evaluate_cases("paper_regulation", [1.5, 0.0], seeds=range(2), progress=False,
    ...                        task__time_limit=2.0)
    >>> print(format_case_table(cases[0]))  # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Union

import numpy as np

from cable_comanip_env.analysis.episode import EpisodeResult, EpisodeTrace
from cable_comanip_env.analysis.jsonable import jsonable
from cable_comanip_env.analysis.metrics import Summary, convergence_time, summarize
from cable_comanip_env.analysis.rollout import Policy, PolicyFactory, admittance_policy_factory, rollout, rollouts
from cable_comanip_env.core.config import overrides_to_tree
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.tools.formatting import align, fmt, fmt_deg, force_text
from cable_comanip_env.tools.plots import MATPLOTLIB_HINT, plot_cases
from cable_comanip_env.tools.progress import EpisodeProgress
from cable_comanip_env.envs.rendering import DEFAULT_HEIGHT, DEFAULT_WIDTH
from cable_comanip_env.tools.outputs import prepare_video_dir
from cable_comanip_env.tools.video import DEFAULT_VIDEO_FPS, EpisodeVideos, check_video_settings

#: A case's aggregate (the one :class:`~cable_comanip_env.analysis.metrics.Summary`).
CaseSummary = Summary

__all__ = ["MATPLOTLIB_HINT", "NEAR_START_OFFSET", "ZERO_FORCE_SPREAD", "CaseResult", "CaseSummary", "EpisodeResult",
           "EpisodeTrace", "Policy", "PolicyFactory", "Theorem3Check", "admittance_policy_factory",
           "convergence_time", "evaluate_cases", "force_text", "format_case_header", "format_case_table",
           "format_report", "format_theorem3_line", "near_start_options", "plot_cases", "results_to_dict", "rollout",
           "summarize", "theorem3_check", "theorem3_prediction"]


# ---------------------------------------------------------------------------- data
@dataclass
class CaseResult:
    """All episodes of one scenario at one internal force.

    Attributes:
        scenario: scenario name or YAML path.
        internal_force: t_L [N].
        overrides: the config overrides applied on top of the scenario (env keyword form).
        position_tolerance: success tolerance on the position error [m].
        attitude_tolerance: success tolerance on the attitude error [rad].
        anchor_offset: d, half the anchor distance [m] (the mirrored equilibrium Q- lies 2d
            from the target).
        time_limit: episode length [s].
        episodes: one result per seed, in seed order.
    """

    scenario: str
    internal_force: float
    overrides: Dict[str, Any]
    position_tolerance: float
    attitude_tolerance: float
    anchor_offset: float
    time_limit: float
    episodes: List[EpisodeResult]

    def summary(self) -> Summary:
        """Aggregate metrics over the seeds (statistics ignore NaN)."""
        return summarize(self.episodes)

    def to_dict(self, include_traces: bool = False, theorem3: bool = False) -> Dict[str, Any]:
        """JSON-able case: settings, summary, every episode and, if asked, the Theorem-3 check
        (meaningful for the admittance baseline only)."""
        out = {
            "scenario": self.scenario,
            "internal_force": self.internal_force,
            "overrides": jsonable(self.overrides),
            "position_tolerance": self.position_tolerance,
            "attitude_tolerance": self.attitude_tolerance,
            "time_limit": self.time_limit,
            "summary": self.summary().to_dict(),
            "episodes": [e.to_dict(include_trace=include_traces) for e in self.episodes],
        }
        if theorem3:
            out["theorem3"] = theorem3_check(self).to_dict()
        return out


# ---------------------------------------------------------------------------- running
def _check_no_internal_force_override(overrides: Mapping[str, Any]) -> None:
    task = overrides_to_tree(overrides).get("task", {})
    if isinstance(task, Mapping) and "internal_force" in task:
        raise ConfigError("internal_force is set per case by internal_forces; do not override it as well")


#: The near-target start of :func:`evaluate_cases`: 1 cm and ~1.1 deg of pitch and yaw off the
#: target, at rest, robots at their equilibrium. Theorem 3 says t_L < 0 leaves even this.
NEAR_START_OFFSET = {"position": (0.01, 0.0, 0.0), "rpy": (0.0, 0.02, 0.02)}


def near_start_options(env: Any) -> dict:
    """``reset`` options that start the load close to the target (:data:`NEAR_START_OFFSET`)."""
    task = getattr(env, "unwrapped", env).config.task
    return {"initial_state": {
        "load_position": np.add(task.target_position, NEAR_START_OFFSET["position"]),
        "load_rpy": np.add(task.target_rpy, NEAR_START_OFFSET["rpy"])}}


def evaluate_cases(scenario: Union[str, Path], internal_forces: Iterable[float], seeds: Iterable[int],
                   progress: bool = True, *, policy_factory: Optional[PolicyFactory] = None,
                   options: Optional[dict] = None, near_start: bool = False,
                   video_dir: Optional[Union[str, Path]] = None, video_camera: Optional[str] = None,
                   video_fps: float = DEFAULT_VIDEO_FPS, video_width: int = DEFAULT_WIDTH,
                   video_height: int = DEFAULT_HEIGHT, **overrides: Any) -> List[CaseResult]:
    """Run `scenario` at every internal force for every seed.

    Every case's env is built before the first episode runs, so a bad scenario or override
    fails at once rather than after minutes of rollouts.

    Args:
        scenario: shipped scenario name or YAML path.
        internal_forces: t_L values [N], one case each.
        seeds: reset seeds, the same for every case (so the cases start from the same states).
        progress: show a tqdm progress bar on stderr (silently none if tqdm is missing).
        policy_factory: ``env -> policy``, called once per episode; default the admittance
            baseline.
        options: ``env.reset`` options for every seeded episode.
        near_start: add one episode per case from :func:`near_start_options` (labelled
            "near"), after the seeded ones.
        video_dir: write one mp4 per episode there, ``tL<force>_seed<seed>.mp4`` (and
            ``tL<force>_near.mp4``; see :mod:`cable_comanip_env.tools.video`; needs the ``video``
            extra). The folder is created if its parent exists, and refused otherwise
            (:func:`~cable_comanip_env.tools.outputs.prepare_video_dir`), before any episode.
        video_camera: the videos' camera (default the tracking camera), see
            :data:`cable_comanip_env.envs.rendering.CAMERAS`.
        video_fps: the videos' frames per second of simulated time (every ``k``-th state drawn,
            :func:`~cable_comanip_env.tools.video.frame_step`).
        video_width, video_height: the videos' frame size [pixels] (even).
        **overrides: config overrides in the env's keyword form (``task__time_limit=5.0``);
            ``internal_force`` is not allowed here.

    Returns:
        One :class:`CaseResult` per internal force, in the given order.

    Raises:
        ValueError: no internal force, no seed, a non-finite internal force, bad video settings or
            a video folder that is refused (nothing is run).
        ConfigError: unknown scenario or bad override (a ValueError).
        ImportError: `video_dir` without imageio / imageio-ffmpeg installed.
    """
    forces = [float(f) for f in internal_forces]
    seed_list = [int(s) for s in seeds]
    if not forces:
        raise ValueError("internal_forces is empty")
    if not seed_list:
        raise ValueError("seeds is empty")
    bad = [f for f in forces if not math.isfinite(f)]
    if bad:
        raise ValueError(f"internal force {bad[0]!r}: expected a finite number [N]")
    _check_no_internal_force_override(overrides)
    factory = policy_factory or admittance_policy_factory
    envs: List[CableComanipEnv] = []
    videos: List[EpisodeVideos] = []
    try:
        for force in forces:
            envs.append(CableComanipEnv(scenario, internal_force=force, **overrides))
        if video_dir is not None:
            check_video_settings(video_fps, video_width, video_height)
            directory = prepare_video_dir(video_dir, "video_dir")
            names = [f"seed{s}" for s in seed_list] + (["near"] if near_start else [])
            for force, env in zip(forces, envs):  # checks imageio and the camera before any rollout
                videos.append(EpisodeVideos(env, directory, f"tL{force_text(force)}", names, camera=video_camera,
                                            fps=video_fps, width=video_width, height=video_height))
        bar = EpisodeProgress(len(forces) * (len(seed_list) + int(near_start)), progress, "evaluate")
        try:
            return [_run_case(scenario, force, overrides, env, factory, seed_list, options, near_start, bar,
                              videos[i] if videos else None)
                    for i, (force, env) in enumerate(zip(forces, envs))]
        finally:
            bar.close()
    finally:
        for video in videos:
            video.close()
        for env in envs:
            env.close()


def _run_case(scenario: Union[str, Path], force: float, overrides: Mapping[str, Any], env: CableComanipEnv,
              factory: PolicyFactory, seeds: Sequence[int], options: Optional[dict], near_start: bool,
              bar: EpisodeProgress, videos: Optional[EpisodeVideos] = None) -> CaseResult:
    if videos is not None:
        factory = videos.policy_factory(factory)

    def count(result: EpisodeResult) -> None:
        if videos is not None:
            videos.end_episode()  # the env still holds the episode's final state
        bar.done(f"t_L={force_text(force)} N seed={result.label}")

    episodes = rollouts(env, factory, seeds, options, on_episode=count)
    if near_start:
        episodes.append(rollout(env, factory(env), None, near_start_options(env), label="near"))
        count(episodes[-1])
    config = env.config
    return CaseResult(
        scenario=str(scenario), internal_force=force, overrides=dict(overrides),
        position_tolerance=config.task.success_position_tolerance,
        attitude_tolerance=config.task.success_attitude_tolerance,
        anchor_offset=config.load.anchor_offset, time_limit=config.task.time_limit, episodes=episodes)


# ---------------------------------------------------------------------------- Theorem 3
@dataclass
class Theorem3Check:
    """What Theorem 3 predicts for a case and whether the observed episodes agree.

    Attributes:
        internal_force: t_L [N].
        prediction: the theorem's statement for this sign of t_L, in words.
        criterion: the observable test applied to the episodes.
        matches: True / False, or None when the test cannot decide (too few seeds).
        detail: the observed numbers behind the verdict.
    """

    internal_force: float
    prediction: str
    criterion: str
    matches: Optional[bool]
    detail: str

    @property
    def verdict(self) -> str:
        """``MATCHES``, ``DOES NOT MATCH`` or ``INCONCLUSIVE``."""
        return {True: "MATCHES", False: "DOES NOT MATCH", None: "INCONCLUSIVE"}[self.matches]

    def to_dict(self) -> Dict[str, Any]:
        """JSON-able."""
        return {"internal_force": self.internal_force, "prediction": self.prediction,
                "criterion": self.criterion, "matches": self.matches, "detail": self.detail}


#: For t_L = 0 the final attitude must differ across starts by more than this [rad].
ZERO_FORCE_SPREAD = math.radians(1.0)


def theorem3_prediction(internal_force: float) -> str:
    """Theorem 3's prediction for the sign of t_L [N], in words."""
    if internal_force > 0:
        return ("t_L > 0 (tension): the desired pose Q+ is locally asymptotically stable -> "
                "converges from every start")
    if internal_force == 0:
        return ("t_L = 0: the equilibrium set (any beam attitude) is stable -> the final attitude "
                "depends on the start")
    return ("t_L < 0 (compression): Q+ is unstable, the mirrored configuration Q- is stable -> "
            "never reaches the target, settles in Q-")


def theorem3_check(case: CaseResult) -> Theorem3Check:
    """Compare a case's episodes with Theorem 3 (for the admittance baseline).

    Tests: t_L > 0: every episode converged; t_L = 0: the final attitude errors spread over
    more than :data:`ZERO_FORCE_SPREAD` across seeds (needs two seeds); t_L < 0: no episode
    succeeded.
    """
    force = case.internal_force
    summary = case.summary()
    n = summary.episodes
    if force > 0:
        criterion = "every episode converged"
        worst = max((e.convergence_time for e in case.episodes if e.convergence_time is not None), default=None)
        detail = f"{summary.converged}/{n} converged" + (
            f" (the slowest after {worst:.1f} s)" if worst is not None else "")
        return Theorem3Check(force, theorem3_prediction(force), criterion, summary.converged == n, detail)
    if force == 0:
        criterion = f"final attitude errors spread over > {math.degrees(ZERO_FORCE_SPREAD):.0f} deg across seeds"
        lo, hi = math.degrees(summary.min_final_attitude_error), math.degrees(summary.max_final_attitude_error)
        spread = hi - lo
        if n < 2 or not math.isfinite(spread):
            return Theorem3Check(force, theorem3_prediction(force), criterion, None,
                                 "needs at least two seeds with finite final attitude errors")
        detail = f"final attitude errors range over {lo:.1f}-{hi:.1f} deg (spread {spread:.1f} deg)"
        return Theorem3Check(force, theorem3_prediction(force), criterion, spread > math.degrees(ZERO_FORCE_SPREAD),
                             detail)
    criterion = "no episode succeeded"
    flipped = sum(e.final_attitude_error > math.pi / 2 for e in case.episodes)
    detail = (f"{summary.successes}/{n} succeeded; {flipped}/{n} ended with the beam reversed towards Q- "
              f"(median final attitude error {math.degrees(summary.median_final_attitude_error):.1f} deg, "
              f"Q- is at 180 deg; median final position error {summary.median_final_position_error:.3f} m, "
              f"Q- is at 2d = {2 * case.anchor_offset:.3f} m)")
    return Theorem3Check(force, theorem3_prediction(force), criterion, summary.successes == 0, detail)


# ---------------------------------------------------------------------------- presentation
_COLUMNS = ("start", "success", "pos err [m]", "att err [deg]", "pitch+yaw [deg]", "conv time [s]",
            "peak T [N]", "return", "effort", "steps", "terminated")


def _episode_row(e: EpisodeResult) -> List[str]:
    return [
        e.label, "yes" if e.success else "no", fmt(e.final_position_error, "{:.4f}"),
        fmt_deg(e.final_attitude_error), fmt_deg(e.final_pitch_yaw_error),
        fmt(e.convergence_time, "{:.2f}"), fmt(e.peak_tension, "{:.2f}"),
        fmt(e.episode_return, "{:.2f}"), fmt(e.control_effort, "{:.2e}"), str(e.steps),
        e.termination_reason or "-",
    ]


def _summary_row(s: Summary) -> List[str]:
    return [
        "all", f"{s.successes}/{s.episodes}", fmt(s.median_final_position_error, "{:.4f}"),
        fmt_deg(s.median_final_attitude_error), "", fmt(s.median_convergence_time, "{:.2f}"),
        fmt(s.max_peak_tension, "{:.2f}"), "", "", "", "",
    ]


def format_case_table(case: CaseResult) -> str:
    """One case as a plain-text table with aligned columns.

    One row per seed, then a summary row: success count, median final position and attitude
    errors, median convergence time of the converged episodes, max peak tension. The effort
    column is the episode's mean of :func:`cable_comanip_env.task.rewards.effort` (|a|²).
    """
    rows = [_episode_row(e) for e in case.episodes]
    summary = case.summary()
    table = align([list(_COLUMNS), *rows, None, _summary_row(summary)])
    legend = (f"summary: success {summary.successes}/{summary.episodes} ({100 * summary.success_rate:.0f} %); "
              "errors and convergence time are medians (converged episodes only for the time); "
              "peak tension is the max")
    return f"{table}\n{legend}"


def format_case_header(case: CaseResult) -> str:
    """One line naming the case and Theorem 3's prediction for it."""
    seeded = sum(e.label != "near" for e in case.episodes)
    near = " + a near-target start" if len(case.episodes) > seeded else ""
    return (f"== t_L = {force_text(case.internal_force)} N  ({case.scenario}, {seeded} seeds{near}, "
            f"{case.time_limit:g} s) -- Theorem 3 predicts: {theorem3_prediction(case.internal_force)}")


def format_theorem3_line(case: CaseResult) -> str:
    """One line: Theorem 3's test for the case and the verdict."""
    check = theorem3_check(case)
    return (f"Theorem 3 check, t_L = {force_text(case.internal_force)} N: {check.verdict} -- {check.detail} "
            f"[test: {check.criterion}]")


def format_report(cases: Sequence[CaseResult]) -> str:
    """Every case's header and table, then one Theorem 3 check line per case."""
    blocks = [f"{format_case_header(c)}\n{format_case_table(c)}" for c in cases]
    checks = "\n".join(format_theorem3_line(c) for c in cases)
    return "\n\n".join(blocks) + "\n\n" + checks


def results_to_dict(cases: Sequence[CaseResult], include_traces: bool = False,
                    theorem3: bool = False) -> Dict[str, Any]:
    """Every case as a JSON-able dict (angles in rad, non-finite numbers as null).

    Args:
        cases: from :func:`evaluate_cases`.
        include_traces: add every episode's per-step trace (large: ~2000 samples per episode).
        theorem3: add each case's :func:`theorem3_check` (for the admittance baseline).
    """
    return {"cases": [c.to_dict(include_traces=include_traces, theorem3=theorem3) for c in cases]}

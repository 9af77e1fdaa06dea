"""Rollouts and episode metrics, for the admittance baseline and for learned policies alike.

A *policy* here is any callable ``observations -> actions`` on the parallel env's dicts
(``{"master": obs, "slave": obs} -> {"master": action, "slave": action}``), e.g.
``AdmittancePolicy(env).act`` or a wrapper around a trained network. :func:`rollout` runs one
episode and returns an :class:`EpisodeResult`; :func:`evaluate_cases` runs a scenario for
several internal forces and seeds; :func:`format_case_table`, :func:`results_to_dict` and
:func:`plot_cases` present the results. :func:`theorem3_check` compares a case with what
Theorem 3 of Tognon et al. (RA-L 2018) predicts for the baseline.

Units: SI (m, s, N); angles are radians in every field and JSON value, degrees only in
printed tables and plots (columns say so).

    >>> from cable_comanip_env.tools.evaluate import evaluate_cases, format_case_table
    >>> cases = evaluate_cases("paper_regulation", [1.5, 0.0], seeds=range(2), progress=False,
    ...                        task__time_limit=2.0)
    >>> print(format_case_table(cases[0]))  # doctest: +SKIP
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from cable_comanip_env.core.config import overrides_to_tree
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.core.params import AGENTS, ConfigError

#: ``observations -> actions`` on the parallel env's per-agent dicts.
Policy = Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]]
#: Builds a policy for a given (parallel) env; called once per episode so stateful policies
#: (e.g. recurrent ones) start fresh.
PolicyFactory = Callable[[Any], Policy]

_TRACE_KEYS = ("load_position_error", "load_attitude_error", "load_pitch_yaw_error")


# ---------------------------------------------------------------------------- data
@dataclass
class EpisodeTrace:
    """Per-sample record of one episode. Sample 0 is the reset state, then one per env step.

    Attributes:
        time: simulation time, shape (n + 1,) [s].
        position_error: |p_L - p̄_L|, shape (n + 1,) [m].
        attitude_error: angle between R_L e1 and R̄_L e1, shape (n + 1,) [rad].
        pitch_yaw_error: |pitch - pitch̄| + |yaw - yaw̄| of the beam axis, shape (n + 1,) [rad].
        cable_tension: tension of each cable, shape (n + 1, 2) [N], columns (master, slave).

    A sample whose infos lack a metric (a wrapper that drops it) is NaN. After a divergence
    the env repeats the last finite metrics, so the final sample stays finite.
    """

    time: np.ndarray
    position_error: np.ndarray
    attitude_error: np.ndarray
    pitch_yaw_error: np.ndarray
    cable_tension: np.ndarray

    def to_dict(self) -> Dict[str, list]:
        """The trace as JSON-able lists (non-finite values become None)."""
        return {
            "time": _json_list(self.time),
            "position_error": _json_list(self.position_error),
            "attitude_error": _json_list(self.attitude_error),
            "pitch_yaw_error": _json_list(self.pitch_yaw_error),
            "cable_tension": {agent: _json_list(self.cable_tension[:, i]) for i, agent in enumerate(AGENTS)},
        }


@dataclass
class EpisodeResult:
    """Metrics of one episode.

    Attributes:
        seed: the seed passed to ``env.reset`` (None: not reseeded).
        label: how the tables name the start ("3" for seed 3, "near" for the near-target start).
        success: ``is_success`` held at the last step and the episode was not terminated.
        final_position_error: load position error at the end [m].
        final_attitude_error: controllable attitude error at the end [rad].
        final_pitch_yaw_error: pitch + yaw error of the beam axis at the end [rad].
        convergence_time: earliest time after which both errors stay below the success
            tolerances until the end [s]; None if they are not below at the end or the
            episode was terminated.
        peak_tension: largest cable tension over both cables and the whole episode [N].
        termination_reason: the env's reason if the episode was terminated, else None
            (it ran to the time limit).
        episode_return: sum of the master's rewards (the team reward by default) [-].
        control_effort: mean over steps, agents and axes of the squared clipped normalised
            action, in [0, 1] [-] (1 would be a saturated command on every axis).
        steps: number of env steps taken.
        trace: the per-step record.
    """

    seed: Optional[int]
    label: str
    success: bool
    final_position_error: float
    final_attitude_error: float
    final_pitch_yaw_error: float
    convergence_time: Optional[float]
    peak_tension: float
    termination_reason: Optional[str]
    episode_return: float
    control_effort: float
    steps: int
    trace: EpisodeTrace = field(repr=False)

    @property
    def converged(self) -> bool:
        """True if the errors settled below the success tolerances (see ``convergence_time``)."""
        return self.convergence_time is not None

    def to_dict(self, include_trace: bool = False) -> Dict[str, Any]:
        """JSON-able metrics (angles in rad; non-finite values become None)."""
        out = {
            "seed": self.seed,
            "start": self.label,
            "success": self.success,
            "final_position_error": _json_float(self.final_position_error),
            "final_attitude_error": _json_float(self.final_attitude_error),
            "final_pitch_yaw_error": _json_float(self.final_pitch_yaw_error),
            "convergence_time": _json_float(self.convergence_time),
            "peak_tension": _json_float(self.peak_tension),
            "termination_reason": self.termination_reason,
            "episode_return": _json_float(self.episode_return),
            "control_effort": _json_float(self.control_effort),
            "steps": self.steps,
        }
        if include_trace:
            out["trace"] = self.trace.to_dict()
        return out


@dataclass
class CaseSummary:
    """Aggregate over the seeds of one case.

    Attributes:
        episodes: number of episodes.
        successes: number of successful episodes.
        success_rate: successes / episodes, in [0, 1].
        converged: number of episodes whose errors settled below the tolerances.
        median_final_position_error: [m].
        median_final_attitude_error: [rad].
        min_final_attitude_error, max_final_attitude_error: range over the seeds [rad].
        median_convergence_time: over the converged episodes only [s]; None if none converged.
        max_peak_tension: largest tension over every episode [N].
    """

    episodes: int
    successes: int
    success_rate: float
    converged: int
    median_final_position_error: float
    median_final_attitude_error: float
    min_final_attitude_error: float
    max_final_attitude_error: float
    median_convergence_time: Optional[float]
    max_peak_tension: float

    @property
    def final_attitude_error_spread(self) -> float:
        """max - min of the final attitude errors over the seeds [rad]."""
        return self.max_final_attitude_error - self.min_final_attitude_error

    def to_dict(self) -> Dict[str, Any]:
        out = {name: _json_float(value) if isinstance(value, float) else value
               for name, value in self.__dict__.items()}
        out["final_attitude_error_spread"] = _json_float(self.final_attitude_error_spread)
        return out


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

    def summary(self) -> CaseSummary:
        """Aggregate metrics over the seeds (medians ignore NaN)."""
        return summarize(self.episodes)

    def to_dict(self, include_traces: bool = False, theorem3: bool = False) -> Dict[str, Any]:
        """JSON-able case: settings, summary, every episode and, if asked, the Theorem-3 check
        (meaningful for the admittance baseline only)."""
        out = {
            "scenario": self.scenario,
            "internal_force": self.internal_force,
            "overrides": _json_value(self.overrides),
            "position_tolerance": self.position_tolerance,
            "attitude_tolerance": self.attitude_tolerance,
            "time_limit": self.time_limit,
            "summary": self.summary().to_dict(),
            "episodes": [e.to_dict(include_trace=include_traces) for e in self.episodes],
        }
        if theorem3:
            out["theorem3"] = theorem3_check(self).to_dict()
        return out


# ---------------------------------------------------------------------------- metrics
def convergence_time(times: Sequence[float], position_errors: Sequence[float], attitude_errors: Sequence[float],
                     position_tolerance: float, attitude_tolerance: float) -> Optional[float]:
    """Earliest sample time after which both errors stay below their tolerances to the end.

    Below means strictly below, as the env's ``is_success``. A NaN error counts as not below.

    Args:
        times: sample times [s], increasing.
        position_errors: [m], same length.
        attitude_errors: [rad], same length.
        position_tolerance: [m].
        attitude_tolerance: [rad].

    Returns:
        The time [s] of the first sample of the final run of samples inside both tolerances
        (the last crossing into the tolerance region), or None if the last sample is outside
        (or there are no samples).
    """
    times = np.asarray(times, dtype=float)
    position_errors = np.asarray(position_errors, dtype=float)
    attitude_errors = np.asarray(attitude_errors, dtype=float)
    if not times.shape == position_errors.shape == attitude_errors.shape:
        raise ValueError(f"times {times.shape}, position_errors {position_errors.shape} and "
                         f"attitude_errors {attitude_errors.shape} must have the same shape")
    inside = (position_errors < position_tolerance) & (attitude_errors < attitude_tolerance)
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    first_inside = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(times[first_inside])


def summarize(episodes: Sequence[EpisodeResult]) -> CaseSummary:
    """Aggregate a list of episode results (see :class:`CaseSummary`)."""
    count = len(episodes)
    successes = sum(e.success for e in episodes)
    converged = [e.convergence_time for e in episodes if e.convergence_time is not None]
    attitude = np.array([e.final_attitude_error for e in episodes], dtype=float)
    return CaseSummary(
        episodes=count,
        successes=successes,
        success_rate=successes / count if count else math.nan,
        converged=len(converged),
        median_final_position_error=_nan_median([e.final_position_error for e in episodes]),
        median_final_attitude_error=_nan_median(attitude),
        min_final_attitude_error=_nan_reduce(np.nanmin, attitude),
        max_final_attitude_error=_nan_reduce(np.nanmax, attitude),
        median_convergence_time=float(np.median(converged)) if converged else None,
        max_peak_tension=_nan_reduce(np.nanmax, [e.peak_tension for e in episodes]),
    )


def _nan_reduce(function, values) -> float:
    array = np.asarray(values, dtype=float)
    return float(function(array)) if np.isfinite(array).any() else math.nan


def _nan_median(values) -> float:
    return _nan_reduce(np.nanmedian, values)


# ---------------------------------------------------------------------------- rollouts
class _TraceRecorder:
    """Collects the per-step infos into lists (cheap next to a ~0.1 ms env step)."""

    def __init__(self):
        self.columns: Dict[str, List[float]] = {key: [] for key in ("time", *_TRACE_KEYS)}
        self.tensions: List[Tuple[float, float]] = []

    def add(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        shared = infos[AGENTS[0]]
        # A metric missing from the infos (e.g. a wrapper dropped it) is recorded as NaN.
        for key in self.columns:
            self.columns[key].append(float(shared.get(key, math.nan)))
        self.tensions.append(tuple(float(infos[a].get("cable_tension", math.nan)) for a in AGENTS))

    def trace(self) -> EpisodeTrace:
        c = self.columns
        return EpisodeTrace(
            time=np.array(c["time"]), position_error=np.array(c["load_position_error"]),
            attitude_error=np.array(c["load_attitude_error"]), pitch_yaw_error=np.array(c["load_pitch_yaw_error"]),
            cable_tension=np.array(self.tensions, dtype=float).reshape(-1, len(AGENTS)))


def _squared_action(actions: Mapping[str, Any]) -> float:
    """Mean squared component of the clipped actions of both agents (what the env applies)."""
    stacked = np.clip(np.asarray([actions[a] for a in AGENTS], dtype=np.float64), -1.0, 1.0)
    return float(np.mean(stacked * stacked))


def rollout(env, policy: Policy, seed: Optional[int], options: Optional[dict] = None,
            label: Optional[str] = None) -> EpisodeResult:
    """Run one episode of the parallel env with `policy` and measure it.

    Args:
        env: a :class:`~cable_comanip_env.CableComanipEnv` (or a wrapper of it with the same
            parallel API).
        policy: ``observations -> actions`` (see :data:`Policy`).
        seed: passed to ``env.reset``.
        options: passed to ``env.reset`` (e.g. ``{"initial_state": {...}}``).
        label: the start's name in tables (default: the seed).

    Returns:
        The episode's :class:`EpisodeResult`.

    Raises:
        ValueError: from the env, for invalid actions or reset options.
    """
    task = getattr(env, "unwrapped", env).config.task
    observations, infos = env.reset(seed=seed, options=options)
    recorder = _TraceRecorder()
    recorder.add(infos)
    total_reward = effort_sum = 0.0
    steps = 0
    terminated = False
    while env.agents:
        actions = policy(observations)
        observations, rewards, terminations, _, infos = env.step(actions)
        steps += 1
        total_reward += float(rewards[AGENTS[0]])
        effort_sum += _squared_action(actions)
        terminated = any(terminations.values())
        recorder.add(infos)
    trace = recorder.trace()
    final = infos[AGENTS[0]]
    converged_at = None if terminated else convergence_time(
        trace.time, trace.position_error, trace.attitude_error,
        task.success_position_tolerance, task.success_attitude_tolerance)
    return EpisodeResult(
        seed=seed,
        label=label if label is not None else str(seed),
        success=bool(final.get("is_success", False)) and not terminated,
        final_position_error=float(trace.position_error[-1]),
        final_attitude_error=float(trace.attitude_error[-1]),
        final_pitch_yaw_error=float(trace.pitch_yaw_error[-1]),
        convergence_time=converged_at,
        peak_tension=_nan_reduce(np.nanmax, trace.cable_tension),
        termination_reason=final.get("termination_reason") if terminated else None,
        episode_return=total_reward,
        control_effort=effort_sum / steps if steps else 0.0,
        steps=steps,
        trace=trace,
    )


def admittance_policy_factory(env) -> Policy:
    """The paper's master-slave admittance baseline (``baselines.AdmittancePolicy``)."""
    # Imported here: the env package itself never depends on the baselines package.
    from baselines import AdmittancePolicy

    return AdmittancePolicy(env).act


def _check_no_internal_force_override(overrides: Mapping[str, Any]) -> None:
    task = overrides_to_tree(overrides).get("task", {})
    if isinstance(task, Mapping) and "internal_force" in task:
        raise ConfigError("internal_force is set per case by internal_forces; do not override it as well")


#: The near-target start of :func:`evaluate_cases`: 1 cm and ~1.1 deg of pitch and yaw off the
#: target, at rest, robots at their equilibrium. Theorem 3 says t_L < 0 leaves even this.
NEAR_START_OFFSET = {"position": (0.01, 0.0, 0.0), "rpy": (0.0, 0.02, 0.02)}


def near_start_options(env) -> dict:
    """``reset`` options that start the load close to the target (:data:`NEAR_START_OFFSET`)."""
    task = getattr(env, "unwrapped", env).config.task
    return {"initial_state": {
        "load_position": np.add(task.target_position, NEAR_START_OFFSET["position"]),
        "load_rpy": np.add(task.target_rpy, NEAR_START_OFFSET["rpy"])}}


def evaluate_cases(scenario: Union[str, Path], internal_forces: Iterable[float], seeds: Iterable[int],
                   progress: bool = True, *, policy_factory: Optional[PolicyFactory] = None,
                   options: Optional[dict] = None, near_start: bool = False,
                   **overrides: Any) -> List[CaseResult]:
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
        **overrides: config overrides in the env's keyword form (``task__time_limit=5.0``);
            ``internal_force`` is not allowed here.

    Returns:
        One :class:`CaseResult` per internal force, in the given order.

    Raises:
        ConfigError: unknown scenario or bad override (a ValueError).
    """
    forces = [float(f) for f in internal_forces]
    seeds = [int(s) for s in seeds]
    if not forces:
        raise ValueError("internal_forces is empty")
    if not seeds:
        raise ValueError("seeds is empty")
    _check_no_internal_force_override(overrides)
    factory = policy_factory or admittance_policy_factory
    envs = [CableComanipEnv(scenario, internal_force=force, **overrides) for force in forces]
    bar = _progress_bar(len(forces) * (len(seeds) + int(near_start)), progress)
    results = []
    try:
        for force, env in zip(forces, envs):
            episodes = []
            for seed in seeds:
                if bar is not None:
                    bar.set_postfix_str(f"t_L={force_text(force)} N seed={seed}")
                episodes.append(rollout(env, factory(env), seed, options))
                if bar is not None:
                    bar.update()
            if near_start:
                episodes.append(rollout(env, factory(env), None, near_start_options(env), label="near"))
                if bar is not None:
                    bar.update()
            results.append(_case_result(scenario, force, overrides, env, episodes))
    finally:
        if bar is not None:
            bar.close()
        for env in envs:
            env.close()
    return results


def _case_result(scenario, force: float, overrides: Mapping[str, Any], env, episodes) -> CaseResult:
    config = env.config
    return CaseResult(
        scenario=str(scenario), internal_force=force, overrides=dict(overrides),
        position_tolerance=config.task.success_position_tolerance,
        attitude_tolerance=config.task.success_attitude_tolerance,
        anchor_offset=config.load.anchor_offset, time_limit=config.task.time_limit, episodes=episodes)


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # tqdm is an optional extra ("eval")
        return None
    # disable=None: no bar when stderr is not a terminal (logs, CI), where it would be noise.
    return tqdm(total=total, unit="episode", desc="evaluate", leave=False, disable=None)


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
        return {True: "MATCHES", False: "DOES NOT MATCH", None: "INCONCLUSIVE"}[self.matches]

    def to_dict(self) -> Dict[str, Any]:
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
        worst = max((e.convergence_time for e in case.episodes if e.converged), default=None)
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
        e.label, "yes" if e.success else "no", _fmt(e.final_position_error, "{:.4f}"),
        _fmt_deg(e.final_attitude_error), _fmt_deg(e.final_pitch_yaw_error),
        _fmt(e.convergence_time, "{:.2f}"), _fmt(e.peak_tension, "{:.2f}"),
        _fmt(e.episode_return, "{:.2f}"), _fmt(e.control_effort, "{:.2e}"), str(e.steps),
        e.termination_reason or "-",
    ]


def _summary_row(s: CaseSummary) -> List[str]:
    return [
        "all", f"{s.successes}/{s.episodes}", _fmt(s.median_final_position_error, "{:.4f}"),
        _fmt_deg(s.median_final_attitude_error), "", _fmt(s.median_convergence_time, "{:.2f}"),
        _fmt(s.max_peak_tension, "{:.2f}"), "", "", "", "",
    ]


def format_case_table(case: CaseResult) -> str:
    """One case as a plain-text table with aligned columns.

    One row per seed, then a summary row: success count, median final position and attitude
    errors, median convergence time of the converged episodes, max peak tension.
    """
    rows = [_episode_row(e) for e in case.episodes]
    summary = case.summary()
    table = _align([list(_COLUMNS), *rows, None, _summary_row(summary)])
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


def _align(rows: Sequence[Optional[Sequence[str]]]) -> str:
    """Right-aligned columns; a None row is a rule. The last column is left-aligned text."""
    cells = [r for r in rows if r is not None]
    widths = [max(len(r[i]) for r in cells) for i in range(len(cells[0]))]
    rule = "-" * (sum(widths) + 2 * (len(widths) - 1))
    lines = []
    for row in rows:
        if row is None:
            lines.append(rule)
            continue
        parts = [cell.rjust(w) for cell, w in zip(row[:-1], widths[:-1])] + [row[-1].ljust(widths[-1])]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines)


def force_text(internal_force: float) -> str:
    """t_L [N] for display: signed (+1.5, -1), and a plain 0 for zero."""
    return "0" if internal_force == 0 else f"{internal_force:+g}"


def _fmt(value: Optional[float], pattern: str) -> str:
    if value is None:
        return "-"
    if not math.isfinite(value):
        return "nan"
    return pattern.format(value)


def _fmt_deg(value: Optional[float]) -> str:
    return _fmt(None if value is None else math.degrees(value), "{:.2f}")


def _json_float(value: Optional[float]) -> Optional[float]:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _json_list(values: np.ndarray) -> list:
    return [_json_float(v) for v in np.asarray(values, dtype=float).tolist()]


def _json_value(value: Any) -> Any:
    """Overrides may hold tuples or numpy values: make them plain JSON types."""
    if isinstance(value, Mapping):
        return {str(k): _json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if isinstance(value, (np.generic,)):
        return value.item()
    if isinstance(value, float):
        return _json_float(value)
    return value


# ---------------------------------------------------------------------------- plot
MATPLOTLIB_HINT = 'plotting needs matplotlib: pip install "cable-comanip-env[eval]"'
_LOG_FLOOR = 1e-6  # errors are plotted on a log axis; an exact zero would vanish from it


def plot_cases(cases: Sequence[CaseResult], path: Union[str, Path], title: Optional[str] = None) -> Path:
    """Position and attitude error over time for every case and seed (log y), saved as an image.

    One column per case; top row position error [m], bottom row attitude error [deg], with the
    success tolerances dashed. Uses matplotlib's Agg backend (no display needed).

    Args:
        cases: from :func:`evaluate_cases`; must not be empty.
        path: output file; the format follows its suffix (``.png``).
        title: figure title; default the scenario name.

    Raises:
        ImportError: matplotlib is not installed (message: how to install it).
    """
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise ImportError(MATPLOTLIB_HINT) from error
    if not cases:
        raise ValueError("plot_cases needs at least one case")
    columns = len(cases)
    figure, axes = plt.subplots(2, columns, figsize=(4.2 * columns, 6.0), sharex="col", sharey="row", squeeze=False)
    for column, case in enumerate(cases):
        top, bottom = axes[0, column], axes[1, column]
        for episode in case.episodes:
            trace = episode.trace
            label = "near-target start" if episode.seed is None else f"seed {episode.label}"
            top.semilogy(trace.time, np.maximum(trace.position_error, _LOG_FLOOR), lw=1.0, label=label)
            bottom.semilogy(trace.time, np.maximum(np.degrees(trace.attitude_error), _LOG_FLOOR), lw=1.0, label=label)
        top.axhline(case.position_tolerance, color="k", ls="--", lw=0.8)
        bottom.axhline(math.degrees(case.attitude_tolerance), color="k", ls="--", lw=0.8)
        top.set_title(f"t_L = {force_text(case.internal_force)} N")
        bottom.set_xlabel("time [s]")
        top.grid(True, which="both", alpha=0.3)
        bottom.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("load position error [m]")
    axes[1, 0].set_ylabel("load attitude error [deg]")
    axes[0, -1].legend(fontsize="small", loc="best")
    figure.suptitle(f"{title or cases[0].scenario} (dashed: success tolerances)")
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path

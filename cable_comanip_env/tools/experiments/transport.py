"""``transport``, ``noise`` and ``uncertainty`` (tech report VI, Figs 4-5; VI-A; VI-B).

The transport (``configs/paper_transport.yaml``): the load moves from [0.5, 0.5, 1] m to
[4.5, 4.5, 5] m (pitch pi/8, yaw pi/9) along a quintic of 30 s or 4 s, the master's command
following the reference, the slave's constant. ``noise`` adds Gaussian noise to the robots'
measurements; ``uncertainty`` adds wrong beliefs (cable rest length +5 %, load mass +20 %) and
plant anchors that differ from the nominal ones the controller believes.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Tuple

import numpy as np

from cable_comanip_env.core.config import available_scenarios
from cable_comanip_env.tools.experiments.base import (ATTITUDE_TOLERANCE, DEG, NOMINAL_ANCHORS, PAPER_NOISE,
                                                      POSITION_TOLERANCE, Column, ExperimentResult, Panel, Run,
                                                      Runner, Series, Verdict, closed_form_errors, number)
from cable_comanip_env.tools.formatting import force_text

#: Used when ``configs/paper_transport.yaml`` is not shipped (yet): the same set-up inline.
TRANSPORT_FALLBACK: Dict[str, Any] = {
    "start_position": (0.5, 0.5, 1.0), "start_rpy": (0.0, math.pi / 8, math.pi / 9),
    "target_position": (4.5, 4.5, 5.0), "target_rpy": (0.0, math.pi / 8, math.pi / 9),
    "internal_force": 1.5, "transport_duration": 30.0, "time_limit": 60.0,
    "workspace_low": (-2.0, -2.0, -2.0), "workspace_high": (8.0, 8.0, 8.0),
}
FORCES = (1.5, 0.0, -1.0)
DURATIONS = (30.0, 4.0)
NOISE_SEEDS, QUICK_NOISE_SEEDS = 3, 1
#: VI-B: the plant's anchors [m] (the controller believes the nominal +-0.433 m).
UNCERTAIN_PLANT_ANCHORS = {"master": (0.5, 0.01, 0.02), "slave": (-0.47, 0.02, 0.03)}
#: VI-B: the controller's beliefs: rest length +5 % (1.05 m), load mass +20 % (1.08 kg).
UNCERTAIN_BELIEFS = {"load": {"mass": 0.9 * 1.2, "anchors": dict(NOMINAL_ANCHORS)},
                     "cables": {"master": {"rest_length": 1.05}, "slave": {"rest_length": 1.05}}}


def transport_setup(**overrides: Any) -> Tuple[str, Dict[str, Any], str]:
    """The transport's scenario, overrides and a note saying which one is used.

    The whole 60 s even in a reduced run: after the 4 s transport the load takes ~40 s to settle
    within 0.02 m (the slave's light damping, B_A2 = 1.3).
    """
    if "paper_transport" in available_scenarios():
        return "paper_transport", dict(overrides), "scenario: configs/paper_transport.yaml (60 s)"
    return ("paper_regulation", {**TRANSPORT_FALLBACK, **overrides},
            "scenario: configs/paper_transport.yaml is not shipped yet; its set-up written inline "
            "(start [0.5, 0.5, 1] m, target [4.5, 4.5, 5] m, pitch pi/8, yaw pi/9, 60 s)")


def _row(run: Run, duration: float) -> Dict[str, Any]:
    steady = run.steady()
    moving = run.time <= duration
    return {
        **run.params, **steady,
        "max_ref_e_p": float(np.nanmax(run.reference_position_error[moving])),
        "max_ref_e_a": float(np.nanmax(run.reference_attitude_error[moving])),
        "t_c": run.episode.convergence_time,
        "at_pose": (not run.terminated and steady["e_p"] < POSITION_TOLERANCE
                    and steady["e_axis"] < ATTITUDE_TOLERANCE),
    }


_COMMON_COLUMNS = [
    Column("e_p", "final e_p [m]", number("{:.4f}")),
    Column("e_axis", "final axis err [deg]", number("{:.2f}", DEG)),
    Column("e_a", "final pitch+yaw [deg]", number("{:.2f}", DEG)),
    Column("max_ref_e_p", "max track e_p [m]", number("{:.3f}")),
    Column("max_ref_e_a", "max track att [deg]", number("{:.1f}", DEG)),
    Column("t_c", "t_c [s]", number("{:.1f}")),
    Column("at_pose", "at pose", number("")),
    Column("terminated", "terminated", lambda v: v or "-"),
]


def _trace_panels(runs: List[Run], label_of) -> List[Panel]:
    position = Panel("time [s]", "load position error [m]", log=True, hlines=[(POSITION_TOLERANCE, "0.02 m")],
                     ymin=1e-4)
    attitude = Panel("time [s]", "beam axis error [deg]", log=True, hlines=[(5.0, "5 deg")], ymin=1e-2)
    for index, run in enumerate(runs):
        trace, color = run.episode.trace, f"C{index % 10}"
        position.series.append(Series(label_of(run), trace.time, trace.position_error, color=color))
        position.series.append(Series(f"{label_of(run)}, to reference", trace.time,
                                      run.reference_position_error, style=":", color=color))
        attitude.series.append(Series(label_of(run), trace.time, np.degrees(trace.attitude_error), color=color))
    return [position, attitude]


def run_transport(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """``transport``: 30 s and 4 s transports for t_L in {1.5, 0, -1} N."""
    durations = (4.0,) if quick else DURATIONS
    forces = (1.5, -1.0) if quick else FORCES
    cases, note = [], ""
    for duration in durations:
        for force in forces:
            scenario, overrides, note = transport_setup(transport_duration=duration, internal_force=force)
            cases.append(({"duration": duration, "internal_force": force}, overrides))
    runs = Runner(scenario, robot_model, cases, progress, "transport").run()
    result = ExperimentResult(
        "transport", "transport along a quintic (tech report VI, Figs 4-5)", robot_model, quick,
        columns=[Column("duration", "T [s]", number("{:g}")), Column("internal_force", "t_L [N]", force_text),
                 *_COMMON_COLUMNS],
        rows=[_row(run, run.params["duration"]) for run in runs],
        settings={"scenario": scenario, "durations": list(durations), "internal_forces": list(forces)},
        notes=[note, "max track: the largest error to the moving reference pose during the transport (t <= T); "
                     "final errors are to the final pose"])
    positive = [row for row in result.rows if row["internal_force"] > 0]
    result.verdicts.append(Verdict(
        "t_L > 0: the load stops at the desired pose (final errors < 0.02 m, 5 deg)",
        all(row["at_pose"] for row in positive),
        "; ".join(f"T={row['duration']:g} s: e_p {row['e_p']:.4f} m, axis {row['e_axis'] * DEG:.2f} deg"
                  for row in positive)))
    result.verdicts.append(Verdict(
        "t_L > 0: the tracking error stays bounded during the transport",
        all(row["terminated"] is None and math.isfinite(row["max_ref_e_p"]) for row in positive),
        "; ".join(f"T={row['duration']:g} s: max {row['max_ref_e_p']:.3f} m, {row['max_ref_e_a'] * DEG:.1f} deg"
                  for row in positive)))
    negative = [row for row in result.rows if row["internal_force"] < 0]
    result.verdicts.append(Verdict(
        "t_L < 0: the load does not stop at the desired pose (Theorem 3)",
        not any(row["at_pose"] for row in negative),
        "; ".join(f"T={row['duration']:g} s: e_p {row['e_p']:.3f} m, axis {row['e_axis'] * DEG:.1f} deg"
                  for row in negative)))
    result.panels = _trace_panels(runs, lambda r: f"T={r.params['duration']:g} s, "
                                                  f"t_L={force_text(r.params['internal_force'])} N")
    return result


def _steady_columns() -> List[Column]:
    return [Column("e_p_mean", "mean e_p last 5 s [m]", number("{:.4f}")),
            Column("e_p_spread", "spread e_p [m]", number("{:.4f}")),
            Column("e_a_mean", "mean pitch+yaw [deg]", number("{:.2f}", DEG)),
            Column("e_a_spread", "spread pitch+yaw [deg]", number("{:.2f}", DEG))]


def _noise_cases(beliefs: bool) -> Tuple[str, List[Tuple[Dict[str, Any], Dict[str, Any]]], str]:
    extra: Dict[str, Any] = {"transport_duration": 4.0, "internal_force": 1.5}
    if beliefs:
        extra.update(controller=UNCERTAIN_BELIEFS, load={"anchors": UNCERTAIN_PLANT_ANCHORS})
    scenario, clean, note = transport_setup(**extra)
    _, noisy, _ = transport_setup(task__observation_noise=PAPER_NOISE, **extra)
    return scenario, [({"noise": "none"}, clean), ({"noise": "VI-A"}, noisy)], note


def run_noise(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """``noise``: the 4 s transport with the paper's measurement noise, against the noiseless run."""
    return _noisy("noise", "the 4 s transport with measurement noise (tech report VI-A)", robot_model, quick,
                  progress, beliefs=False)


def run_uncertainty(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """``uncertainty``: the noisy 4 s transport with wrong beliefs and other plant anchors."""
    return _noisy("uncertainty", "noise and a wrong model (tech report VI-B)", robot_model, quick, progress,
                  beliefs=True)


def _noisy(name: str, title: str, robot_model: str, quick: bool, progress: bool, beliefs: bool) -> ExperimentResult:
    scenario, (clean, noisy), note = _noise_cases(beliefs)
    seeds = range(QUICK_NOISE_SEEDS if quick else NOISE_SEEDS)
    clean_runner = Runner(scenario, robot_model, [clean], progress, name)
    closed = closed_form_errors(clean_runner.cases[0][1])
    runs = clean_runner.run()
    runs += Runner(scenario, robot_model, [noisy], progress, name, seeds=seeds).run()
    result = ExperimentResult(
        name, title, robot_model, quick,
        columns=[Column("noise", "noise", str), Column("seed", "seed", str), *_COMMON_COLUMNS[:3],
                 *_steady_columns(), Column("terminated", "terminated", lambda v: v or "-")],
        rows=[_row(run, 4.0) for run in runs],
        settings={"scenario": scenario, "noise_std": PAPER_NOISE, "seeds": list(seeds), "closed_form": closed,
                  **({"controller": UNCERTAIN_BELIEFS, "plant_anchors": UNCERTAIN_PLANT_ANCHORS} if beliefs else {})},
        notes=[note, "noise: zero-mean Gaussian, std 0.005 m, 0.01 m/s, 0.01 N on each robot's measured "
                     "position, velocity and cable force; steady values over the last 5 s"])
    if beliefs:
        result.notes.append("beliefs: rest length 1.05 m (+5 %), load mass 1.08 kg (+20 %), anchors +-0.433 m; "
                            "plant anchors Lb_1 = [0.5, 0.01, 0.02], Lb_2 = [-0.47, 0.02, 0.03] m")
    noisy_rows = [row for row in result.rows if row["noise"] != "none"]
    clean_row = result.rows[0]
    if not beliefs:
        result.verdicts.append(Verdict(
            "with noise the load still reaches the pose (mean errors over the last 5 s < 0.02 m, 5 deg)",
            all(row["terminated"] is None and row["e_p_mean"] < POSITION_TOLERANCE
                and row["e_a_mean"] < ATTITUDE_TOLERANCE for row in noisy_rows),
            ", ".join(f"seed {row['seed']}: {row['e_p_mean']:.4f} m, {row['e_a_mean'] * DEG:.2f} deg"
                      for row in noisy_rows)))
        result.verdicts.append(Verdict(
            "small oscillations (spread over the last 5 s below the tolerances)",
            all(row["e_p_spread"] < POSITION_TOLERANCE and row["e_a_spread"] < ATTITUDE_TOLERANCE
                for row in noisy_rows),
            ", ".join(f"seed {row['seed']}: {row['e_p_spread']:.4f} m, {row['e_a_spread'] * DEG:.2f} deg"
                      for row in noisy_rows)))
    else:
        result.verdicts.append(Verdict(
            "stays stable (no limit broken; the noiseless run varies less than the tolerances over the last 5 s)",
            all(row["terminated"] is None for row in result.rows) and clean_row["e_p_spread"] < POSITION_TOLERANCE
            and clean_row["e_a_spread"] < ATTITUDE_TOLERANCE,
            f"noiseless spread {clean_row['e_p_spread']:.4f} m, {clean_row['e_a_spread'] * DEG:.2f} deg; "
            f"{sum(row['terminated'] is not None for row in result.rows)} terminated"))
        result.verdicts.append(Verdict(
            "settles near, not at, the pose (steady error above the tolerance, below 0.5 m)",
            all(0.5 > row["e_p_mean"] and (row["e_p_mean"] >= POSITION_TOLERANCE
                                           or row["e_a_mean"] >= ATTITUDE_TOLERANCE) for row in result.rows),
            ", ".join(f"{row['noise']}/{row['seed']}: {row['e_p_mean']:.3f} m, {row['e_a_mean'] * DEG:.1f} deg"
                      for row in result.rows)))
        result.verdicts.append(Verdict(
            "(ours) the noiseless run rests where the closed form puts it (within 5 mm, 0.5 deg)",
            abs(clean_row["e_p"] - closed["e_p_theory"]) < 5e-3 and abs(clean_row["e_a"] - closed["e_a_theory"])
            < math.radians(0.5),
            f"simulated {clean_row['e_p']:.4f} m, {clean_row['e_a'] * DEG:.2f} deg; closed form "
            f"{closed['e_p_theory']:.4f} m, {closed['e_a_theory'] * DEG:.2f} deg (ideal robots, no noise)"))
    result.panels = _trace_panels(runs, lambda r: f"noise {r.params['noise']}, seed {r.params['seed']}")
    if beliefs:
        result.panels[0].hlines.append((closed["e_p_theory"], "closed form"))
        result.panels[1].hlines.append((closed["e_axis_theory"] * DEG, "closed form"))
    return result

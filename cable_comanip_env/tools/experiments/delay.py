"""``delay_margin`` (beyond the paper): the paper's regulation against actuation lag, observation delay and motor lag.

The paper's regulation scenario (t_L = 1.5 N, Table I's gains, the scenario's seeded starts,
40 s) with one of, per row:

* ``disturbances.actuation_lag`` tau (0-80 ms): a first-order lag between the commanded and
  the applied acceleration (discrete, per control period);
* ``disturbances.observation_delay`` (0-80 ms, whole control periods of 20 ms): each robot's
  observation that old;
* for the quadrotor only, the rotor-level model's ``motor_time_constant_up`` = ``_down``
  (0-60 ms) on both robots (the ideal robot has no motors: no such rows).

Beside each row, the linearised prediction (:mod:`cable_comanip_env.core.delay_margin`): the
sampled closed loop about the target equilibrium, with the row's lag or delay, is stable when its
spectral radius is below 1; ``growth`` is the slowest-decaying mode's rate -zeta omega [1/s]
(> 0: the oscillation grows). The model has no inner loop and no motors: the motor rows carry no
prediction. The verdicts compare the largest swept value at which every seed succeeds with the
predicted critical lag (bisection) and the first unstable whole-period delay.
"""

from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from cable_comanip_env.core import delay_margin
from cable_comanip_env.tools.experiments.base import (Column, ExperimentResult, Panel, Runner, Series, Verdict,
                                                      number)

#: Swept values per disturbance [s] (delays: whole control periods of 0.02 s).
LAGS = tuple(round(0.01 * i, 3) for i in range(9))           # 0 ... 80 ms
DELAYS = tuple(round(0.02 * i, 3) for i in range(5))         # 0 ... 80 ms
MOTOR_TIME_CONSTANTS = tuple(round(0.01 * i, 3) for i in range(7))  # 0 ... 60 ms
QUICK_LAGS, QUICK_DELAYS, QUICK_MOTOR_TIME_CONSTANTS = (0.0, 0.08), (0.04,), (0.03,)
SEEDS, QUICK_SEEDS = 3, 1
TIME_LIMIT, QUICK_TIME_LIMIT = 40.0, 30.0
#: The issue's reading of the paper's gains: "about 40 ms of lag or delay margin" [s]; the sweep
#: brackets the critical value between the last value every seed survives and the first one a seed
#: fails at, and that bracket must meet CLAIMED_MARGIN +- ABOUT.
CLAIMED_MARGIN, ABOUT = 0.04, 0.01
KINDS = ("actuation_lag", "observation_delay", "motor_time_constant")
LABELS = {"actuation_lag": "actuation lag", "observation_delay": "observation delay",
          "motor_time_constant": "motor time constant"}


def _overrides(kind: str, value: float, limit: float) -> Dict[str, Any]:
    if kind == "motor_time_constant":
        motors = {"motor_time_constant_up": value, "motor_time_constant_down": value}
        return {"robots": {"master": dict(motors), "slave": dict(motors)}, "time_limit": limit}
    return {"disturbances": {kind: value}, "time_limit": limit}


def _prediction(loop: delay_margin.LinearLoop, kind: str, value: float) -> Tuple[Optional[bool], Optional[float]]:
    """(stable, growth rate [1/s]) of the linear loop with the row's lag or delay (None, None for motors)."""
    if kind == "motor_time_constant":
        return None, None
    lag = value if kind == "actuation_lag" else 0.0
    steps = round(value / loop.period) if kind == "observation_delay" else 0
    mode = delay_margin.dominant_mode(loop, lag, steps)
    return delay_margin.spectral_radius(loop, lag, steps) < 1.0, -mode.damping_ratio * mode.frequency


def run(robot_model: str, quick: bool, progress: bool) -> ExperimentResult:
    """Run ``delay_margin`` (see the module docstring)."""
    sweeps: Dict[str, Sequence[float]] = {
        "actuation_lag": QUICK_LAGS if quick else LAGS, "observation_delay": QUICK_DELAYS if quick else DELAYS}
    if robot_model == "quadrotor":
        sweeps["motor_time_constant"] = QUICK_MOTOR_TIME_CONSTANTS if quick else MOTOR_TIME_CONSTANTS
    limit = QUICK_TIME_LIMIT if quick else TIME_LIMIT
    seeds = range(QUICK_SEEDS if quick else SEEDS)
    cases = [({"kind": kind, "value": value}, _overrides(kind, value, limit))
             for kind, values in sweeps.items() for value in values]
    runner = Runner("paper_regulation", robot_model, cases, progress, "delay_margin", seeds)
    loop = delay_margin.linearise(runner.cases[0][1].config)
    predictions = [_prediction(loop, params["kind"], params["value"]) for params, _ in runner.cases]
    runs = runner.run()
    per_case = len(runner.seeds)
    rows: List[Dict[str, Any]] = []
    for index, (stable, growth) in enumerate(predictions):
        group = runs[index * per_case:(index + 1) * per_case]
        episodes = [r.episode for r in group]
        successes = sum(e.success for e in episodes)
        spreads = [r.steady()["e_p_spread"] for r in group]
        params = group[0].params
        rows.append({"kind": params["kind"], "value": params["value"],
                     "success": f"{successes}/{len(episodes)}", "successes": successes, "episodes": len(episodes),
                     "median_e_p": float(np.median([e.final_position_error for e in episodes])),
                     "median_e_att": float(np.median([e.final_attitude_error for e in episodes])),
                     "max_e_p_spread": float(max(spreads)),
                     "terminated": sum(e.termination_reason is not None for e in episodes),
                     "predicted_stable": stable, "growth": growth})
    critical_lag = delay_margin.critical_lag(loop)
    critical_steps = delay_margin.critical_delay(loop)
    critical_delay = None if critical_steps is None else critical_steps * loop.period
    undelayed = delay_margin.dominant_mode(loop)
    slow = _cable_load_mode(loop)
    result = ExperimentResult(
        "delay_margin", "lag, delay and motor margins of the paper's gains (beyond the paper)", robot_model, quick,
        columns=[Column("kind", "disturbance", lambda v: LABELS[v]), Column("value", "value [ms]", number("{:g}", 1e3)),
                 Column("success", "success", str), Column("median_e_p", "median e_p [m]", number("{:.4f}")),
                 Column("median_e_att", "median e_att [deg]", number("{:.2f}", 180.0 / math.pi)),
                 Column("max_e_p_spread", "max e_p spread, last 5 s [m]", number("{:.4f}")),
                 Column("terminated", "terminated", str),
                 Column("predicted_stable", "predicted stable", number("{}")),
                 Column("growth", "predicted growth [1/s]", number("{:+.3f}"))],
        rows=rows,
        settings={"scenario": "paper_regulation", "sweeps": {k: list(v) for k, v in sweeps.items()},
                  "seeds": list(seeds), "time_limit": limit, "predicted_critical_lag": critical_lag,
                  "predicted_critical_delay": critical_delay,
                  "cable_load_mode": {"frequency": slow.frequency, "damping_ratio": slow.damping_ratio},
                  "undelayed_dominant_mode": {"frequency": undelayed.frequency,
                                              "damping_ratio": undelayed.damping_ratio}},
        notes=[f"starts: the scenario's distribution, one per seed; {limit:g} s each; success: e_p < 0.02 m and "
               "e_att < 5 deg at the end; e_p spread: max - min of e_p over the last 5 s (a growing oscillation "
               "shows here before it breaks a limit)",
               "prediction: core.delay_margin, the linearised loop about the target equilibrium sampled every "
               "0.02 s (ideal robots, no inner loop or motors; none for the motor rows); growth: -zeta omega of "
               "its slowest-decaying mode",
               f"linear loop without lag or delay (continuous, unsampled): the least-damped oscillation is the "
               f"vertical slave-cable-load mode at {slow.frequency:.2f} rad/s, damping ratio {slow.damping_ratio:.3f};"
               f" predicted critical lag {_ms(critical_lag)}, first unstable delay {_ms(critical_delay)}"])
    _verdicts(result, rows, critical_lag, critical_delay, quick)
    result.panels = _panels(rows, loop, sweeps)
    return result


def _cable_load_mode(loop: delay_margin.LinearLoop) -> delay_margin.Mode:
    """The least-damped oscillating eigenvalue of the continuous, undelayed loop."""
    values = delay_margin.continuous_modes(loop)
    s = next(v for v in values if abs(v.imag) > 1e-9)
    return delay_margin.Mode(float(abs(s)), float(-s.real / abs(s)))


def _ms(value: Optional[float]) -> str:
    return "none in range" if value is None else f"{1e3 * value:.1f} ms"


def _margin(rows: Sequence[Dict[str, Any]], kind: str) -> Tuple[Optional[float], Optional[float]]:
    """(the largest swept value up to which every seed succeeds, the first value where one fails) [s]."""
    chosen = sorted((row for row in rows if row["kind"] == kind), key=lambda row: row["value"])
    last, first_failure = None, None
    for row in chosen:
        if row["successes"] < row["episodes"]:
            first_failure = row["value"]
            break
        last = row["value"]
    return last, first_failure


def _verdicts(result: ExperimentResult, rows, critical_lag, critical_delay, quick: bool) -> None:
    steps = {"actuation_lag": LAGS[1] - LAGS[0], "observation_delay": DELAYS[1] - DELAYS[0]}
    predicted = {"actuation_lag": critical_lag, "observation_delay": critical_delay}
    for kind in ("actuation_lag", "observation_delay"):
        last, failure = _margin(rows, kind)
        detail = (f"every seed succeeds up to {_ms(last)}, "
                  + (f"first failure at {_ms(failure)}" if failure is not None else "no failure in the sweep")
                  + f"; predicted {'critical lag' if kind == 'actuation_lag' else 'first unstable delay'} "
                  + _ms(predicted[kind]))
        # the critical value lies in (last, failure]: it is "about 40 ms" when that interval meets 40 +- 10 ms
        about = None
        if not quick and failure is not None:
            about = (last is None or last < CLAIMED_MARGIN + ABOUT - 1e-9) and failure > CLAIMED_MARGIN - ABOUT + 1e-9
        result.verdicts.append(Verdict(f"the paper's gains lose stability at about {1e3 * CLAIMED_MARGIN:g} ms of "
                                       f"{LABELS[kind]} (the sweep brackets the critical value within "
                                       f"{1e3 * (CLAIMED_MARGIN - ABOUT):g}-{1e3 * (CLAIMED_MARGIN + ABOUT):g} ms)",
                                       about, detail))
        # the first swept value the linear loop calls unstable, against the first one a seed fails at
        unstable = [row["value"] for row in rows if row["kind"] == kind and row["predicted_stable"] is False]
        first_unstable = min(unstable) if unstable else None
        agrees = None
        if not quick and first_unstable is not None and failure is not None:
            agrees = abs(failure - first_unstable) <= steps[kind] + 1e-9
        result.verdicts.append(Verdict(
            f"(ours) the linearised loop predicts the first failing {LABELS[kind]} within one sweep step "
            f"({1e3 * steps[kind]:g} ms)", agrees,
            f"simulated first failure {_ms(failure)}, first swept value predicted unstable {_ms(first_unstable)} "
            f"(critical {_ms(predicted[kind])})"))
    motors = [row for row in rows if row["kind"] == "motor_time_constant"]
    if motors:
        last, failure = _margin(rows, "motor_time_constant")
        ending = f"first failure at {_ms(failure)}" if failure is not None else "no failure in the sweep"
        result.notes.append(f"motor time constant (quadrotor, not predicted): every seed succeeds up to {_ms(last)}, "
                            + ending)


def _panels(rows, loop: delay_margin.LinearLoop, sweeps: Dict[str, Sequence[float]]) -> List[Panel]:
    styles = {"actuation_lag": "o-", "observation_delay": "s--", "motor_time_constant": "^:"}
    colours = {"actuation_lag": "C0", "observation_delay": "C1", "motor_time_constant": "C2"}
    success = Panel("lag, delay or motor time constant [ms]", "success [%]")
    growth = Panel("lag or delay [ms]", "predicted growth rate -zeta omega [1/s]", hlines=[(0.0, "stability boundary")])
    for kind in sweeps:
        chosen = sorted((row for row in rows if row["kind"] == kind), key=lambda row: row["value"])
        x = 1e3 * np.array([row["value"] for row in chosen])
        success.series.append(Series(f"simulated, {LABELS[kind]}", x,
                                     np.array([100.0 * row["successes"] / row["episodes"] for row in chosen]),
                                     style=styles[kind], color=colours[kind]))
    top = max(LAGS[-1], max(sweeps["actuation_lag"]))
    lags = np.linspace(0.0, top, 81)
    rates = [-m.damping_ratio * m.frequency for m in (delay_margin.dominant_mode(loop, lag) for lag in lags)]
    growth.series.append(Series("linear model, actuation lag", 1e3 * lags, np.array(rates), "-",
                                colours["actuation_lag"]))
    delays = np.arange(0, round(DELAYS[-1] / loop.period) + 1)
    rates = [-m.damping_ratio * m.frequency for m in (delay_margin.dominant_mode(loop, 0.0, int(d)) for d in delays)]
    growth.series.append(Series("linear model, observation delay", 1e3 * loop.period * delays, np.array(rates), "s--",
                                colours["observation_delay"]))
    return [success, growth]

"""The one rollout and metrics implementation (cable_comanip_env.analysis), on hand-made data and short episodes."""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from cable_comanip_env.analysis.jsonable import json_float, json_list, jsonable
from cable_comanip_env.analysis.metrics import (convergence_time, nan_median, nan_percentile, nan_percentile_bands,
                                                nan_reduce, summarize)
from cable_comanip_env.analysis.rollout import admittance_policy_factory, rollout, rollouts, step_effort
from cable_comanip_env.analysis.seeds import FIRST_HELD_OUT_SEED, HELD_OUT_SEEDS, all_held_out
from cable_comanip_env.core.config import load_config
from cable_comanip_env.envs.parallel import CableComanipEnv
from cable_comanip_env.task.rewards import effort
from episodes import HAND, episode  # tests/episodes.py: hand-made episode results

# ---------------------------------------------------------------------------- convergence time
TOL_P, TOL_A = 0.02, math.radians(5.0)
TIMES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
SMALL_ANGLE = [0.01] * 6


def test_convergence_time_is_the_last_crossing_into_tolerance():
    # Inside at 0.5 s, out again at 1.0 s, inside from 1.5 s to the end -> 1.5 s.
    position = [0.5, 0.01, 0.03, 0.01, 0.005, 0.001]
    assert convergence_time(TIMES, position, SMALL_ANGLE, TOL_P, TOL_A) == 1.5


def test_convergence_time_needs_both_errors_inside():
    position = [0.5, 0.01, 0.01, 0.01, 0.01, 0.01]       # inside from 0.5 s
    attitude = [0.3, 0.3, 0.3, 0.01, 0.3, 0.01]          # inside for good only from 2.5 s
    assert convergence_time(TIMES, position, attitude, TOL_P, TOL_A) == 2.5


def test_convergence_time_none_when_outside_at_the_end():
    position = [0.5, 0.01, 0.01, 0.01, 0.01, 0.03]
    assert convergence_time(TIMES, position, SMALL_ANGLE, TOL_P, TOL_A) is None
    assert convergence_time([], [], [], TOL_P, TOL_A) is None


def test_convergence_time_zero_when_always_inside():
    assert convergence_time(TIMES, [0.01] * 6, SMALL_ANGLE, TOL_P, TOL_A) == 0.0


def test_convergence_time_is_strict_and_nan_counts_as_outside():
    on_the_boundary = [0.5, 0.01, 0.01, 0.02, 0.01, 0.01]  # 0.02 is not < 0.02
    assert convergence_time(TIMES, on_the_boundary, SMALL_ANGLE, TOL_P, TOL_A) == 2.0
    with_nan = [0.01, 0.01, math.nan, 0.01, 0.01, 0.01]
    assert convergence_time(TIMES, with_nan, SMALL_ANGLE, TOL_P, TOL_A) == 1.5
    assert convergence_time(TIMES, [0.01] * 5 + [math.nan], SMALL_ANGLE, TOL_P, TOL_A) is None


def test_convergence_time_rejects_mismatched_lengths():
    with pytest.raises(ValueError, match="same shape"):
        convergence_time([0.0, 1.0], [0.0], [0.0, 0.0], TOL_P, TOL_A)


# ---------------------------------------------------------------------------- NaN-safe reductions
def test_reductions_ignore_nan_and_give_nan_without_a_finite_value():
    values = [3.0, math.nan, 1.0, 2.0, 10.0]
    assert nan_median(values) == 2.5                         # of 1, 2, 3, 10
    # p90 of 1, 2, 3, 10 by linear interpolation: rank 0.9 * 3 = 2.7 -> 3 + 0.7 * (10 - 3)
    assert nan_percentile(values, 90) == pytest.approx(7.9)
    assert nan_reduce(np.nanmax, values) == 10.0
    with _no_warning():
        assert math.isnan(nan_median([math.nan, math.nan])) and math.isnan(nan_percentile([], 90))
        assert math.isnan(nan_reduce(np.nanmax, [math.inf * 0]))


@contextlib.contextmanager
def _no_warning():
    """Fail on any RuntimeWarning (NumPy's all-NaN slice warning) inside the block."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        yield


def test_percentile_bands_per_sample_with_an_all_nan_column():
    values = np.array([[1.0, math.nan, 0.0], [2.0, math.nan, 10.0], [3.0, math.nan, math.nan]])
    with _no_warning():
        median, low, high = nan_percentile_bands(values)
    assert median[0] == 2.0 and low[0] == pytest.approx(1.2) and high[0] == pytest.approx(2.8)
    assert math.isnan(median[1]) and math.isnan(high[1])
    assert median[2] == 5.0 and high[2] == pytest.approx(9.0)


# ---------------------------------------------------------------------------- summaries
def test_summary_of_hand_made_episodes():
    s = summarize(HAND)
    assert (s.episodes, s.successes, s.converged, s.success_rate) == (4, 2, 2, 0.5)
    assert s.median_final_position_error == pytest.approx(0.01)              # NaN ignored: of 0.002, 0.01, 0.3
    assert s.p90_final_position_error == pytest.approx(0.01 + 0.8 * 0.29)    # linear interpolation
    assert s.median_final_attitude_error == pytest.approx(0.06)
    assert s.p90_final_attitude_error == pytest.approx(0.1 + 0.7 * 0.4)
    assert (s.min_final_attitude_error, s.max_final_attitude_error) == (0.01, 0.5)
    assert s.final_attitude_error_spread == pytest.approx(0.49)
    assert s.median_convergence_time == pytest.approx(2.0)                  # converged episodes only
    assert s.max_peak_tension == 9.0 and s.median_peak_tension == pytest.approx(5.5)
    assert s.mean_control_effort == pytest.approx(0.15)
    assert s.mean_return == pytest.approx(-5.0) and s.std_return == pytest.approx(math.sqrt(5.0))
    assert s.terminations == {"cable_broken": 1, "overspeed": 1} and s.terminated == 2
    none = summarize([episode(0, False, 0.3, 0.5)])
    assert none.median_convergence_time is None and none.converged == 0 and none.std_return == 0.0


def test_summary_of_nothing_and_of_all_nan_metrics_is_nan_not_an_error():
    empty = summarize([])
    assert empty.episodes == 0 and math.isnan(empty.success_rate) and math.isnan(empty.max_peak_tension)
    lost = summarize([episode(0, False, math.nan, math.nan, tension=math.nan, ret=math.nan, effort=math.nan)])
    assert math.isnan(lost.median_final_position_error) and math.isnan(lost.mean_return)
    data = json.loads(json.dumps(lost.to_dict(), allow_nan=False))
    assert data["median_final_position_error"] is None and data["final_attitude_error_spread"] is None
    assert data["successes"] == 0 and data["terminations"] == {} and data["terminated"] == 0


# ---------------------------------------------------------------------------- JSON
def test_jsonable_makes_plain_strict_json():
    value = {"a": np.float32(1.5), 2: (np.int64(3), np.bool_(True)), "nan": math.nan, "inf": -math.inf,
             "array": np.array([[1.0, np.nan]]), "date": datetime.date(2026, 1, 2), "path": Path("x/y"),
             "nested": [{"none": None, "s": "t"}]}
    out = jsonable(value)
    assert out == {"a": 1.5, "2": [3, True], "nan": None, "inf": None, "array": [[1.0, None]],
                   "date": "2026-01-02", "path": str(Path("x/y")), "nested": [{"none": None, "s": "t"}]}
    assert type(out["2"][0]) is int and type(out["2"][1]) is bool
    json.dumps(out, allow_nan=False)
    assert json_float(None) is None and json_float(np.float64(2.0)) == 2.0 and json_float(math.inf) is None
    assert json_list(np.array([1.0, math.nan])) == [1.0, None]


# ---------------------------------------------------------------------------- rollouts
def constant_policy(value):
    action = np.full(3, value, dtype=np.float32)
    return lambda observations: {agent: action for agent in observations}


def test_step_effort_is_the_task_effort_of_the_clipped_actions():
    actions = {"master": np.array([0.5, -0.5, 0.0]), "slave": np.array([3.0, 0.0, 0.0])}
    # master |a|^2 = 0.5, slave clipped to (1, 0, 0): |a|^2 = 1 -> mean 0.75
    assert step_effort(actions) == pytest.approx(0.75)
    assert step_effort(actions) == pytest.approx(effort(np.array([[0.5, -0.5, 0.0], [1.0, 0.0, 0.0]])))


def test_rollout_records_every_step_and_hand_computable_metrics():
    env = CableComanipEnv(task__time_limit=0.1)   # 5 steps
    result = rollout(env, constant_policy(0.5), seed=3)
    trace = result.trace
    assert result.steps == 5 and trace.time.shape == (6,) and trace.cable_tension.shape == (6, 2)
    assert trace.time[0] == 0.0 and trace.time[-1] == pytest.approx(0.1)
    assert result.control_effort == pytest.approx(0.75)    # |a|^2 = 3 * 0.25 for each robot
    # The team reward per step is -(e_p + e_R + 0.01 * |a|^2) with |a|^2 = 0.75 for both agents.
    expected = -np.sum(trace.position_error[1:] + trace.attitude_error[1:] + 0.01 * 0.75)
    assert result.episode_return == pytest.approx(expected)
    assert result.peak_tension == pytest.approx(trace.cable_tension.max())
    assert result.final_position_error == trace.position_error[-1]
    assert result.termination_reason is None and result.label == "3"


def test_rollout_clips_the_effort_and_reports_a_termination():
    env = CableComanipEnv(task__time_limit=5.0)
    result = rollout(env, lambda obs: {"master": np.ones(3) * 3.0, "slave": -np.ones(3) * 3.0}, seed=0)
    assert result.control_effort == pytest.approx(3.0)      # clipped to +-1 like the env does: |a|^2 = 3
    assert result.termination_reason is not None and result.steps < 250
    assert not result.success and result.convergence_time is None


def test_rollouts_reuse_the_env_with_a_fresh_policy_per_seed():
    env = CableComanipEnv(task__time_limit=0.2)
    built, seen = [], []

    def factory(e):
        built.append(e)
        return admittance_policy_factory(e)

    results = rollouts(env, factory, [4, 7], on_episode=lambda r: seen.append(r.seed))
    assert [r.seed for r in results] == [4, 7] == seen and built == [env, env]
    again = rollout(env, admittance_policy_factory(env), 7)
    np.testing.assert_array_equal(again.trace.position_error, results[1].trace.position_error)  # seed = start


class DivergingEnv:
    """Two steps, then the infos the real env gives when MuJoCo diverges (no error keys)."""

    def __init__(self):
        self.config = load_config()
        self.agents = []

    def _infos(self, t, error):
        return {a: {"time": t, "load_position_error": error, "load_attitude_error": error,
                    "load_pitch_yaw_error": error, "cable_tension": 4.0 + t, "is_success": False,
                    "termination_reason": None} for a in ("master", "slave")}

    def reset(self, seed=None, options=None):
        self.agents, self.t = ["master", "slave"], 0
        return {a: np.zeros(15) for a in self.agents}, self._infos(0.0, 0.1)

    def step(self, actions):
        self.t += 1
        done = self.t == 2
        infos = ({a: {"termination_reason": "non_finite_state", "is_success": False, "time": 0.04}
                  for a in self.agents} if done else self._infos(0.02, 0.05))
        if done:
            self.agents = []
        return ({a: np.zeros(15) for a in actions}, {a: -1.0 for a in actions}, {a: done for a in actions},
                {a: False for a in actions}, infos)


def test_rollout_survives_the_divergence_infos():
    result = rollout(DivergingEnv(), constant_policy(0.0), seed=0)
    assert result.steps == 2 and result.termination_reason == "non_finite_state" and not result.success
    assert math.isnan(result.final_position_error) and result.convergence_time is None
    assert result.peak_tension == pytest.approx(4.02) and result.episode_return == -2.0
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["final_position_error"] is None


# ---------------------------------------------------------------------------- seed contract
def test_held_out_seeds():
    assert HELD_OUT_SEEDS == tuple(range(10_000, 10_020)) and FIRST_HELD_OUT_SEED == 10_000
    assert all_held_out(HELD_OUT_SEEDS) and not all_held_out([10_000, 9_999])

"""The comparison harness: same starts for every contender, summaries, tables, JSON, plot, bad input."""

from __future__ import annotations

import json
import math
import re
import sys

import numpy as np
import pytest

from cable_comanip_env import ConfigError
from cable_comanip_env.tools.compare import (
    FIRST_HELD_OUT_SEED,
    HELD_OUT_SEEDS,
    Comparison,
    Contender,
    ContenderResult,
    baseline_contender,
    compare,
    comparison_to_dict,
    format_comparison,
    format_comparison_markdown,
    plot_comparison,
    summarize_contender,
)
from cable_comanip_env.analysis import seeds as seed_contract
from cable_comanip_env.analysis.metrics import Summary, summarize
from cable_comanip_env.tools.evaluate import admittance_policy_factory
from episodes import HAND  # tests/episodes.py: hand-made episode results

# The tests share a costly module-scoped fixture (the comparison's rollouts): one xdist worker runs
# them all, so it is built once per suite, not once per worker (pyproject's --dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_comparison")

SEEDS = (10_000, 10_001, 10_002)
SHORT = {"task__time_limit": 2.0}  # 100 steps per episode


# ---------------------------------------------------------------------------- contenders
class Recorder:
    """Wraps a policy factory: records the envs it is given and each episode's first observations."""

    def __init__(self, factory):
        self.factory = factory
        self.envs = []
        self.first_observations = []

    def __call__(self, env):
        self.envs.append(env)
        policy = self.factory(env)
        first = []

        def act(observations):
            if not first:
                first.append(True)
                self.first_observations.append({a: np.array(o, copy=True) for a, o in observations.items()})
            return policy(observations)
        return act


def hold_still_factory(env):
    """Zero accelerations: the robots stay where they start."""
    return lambda observations: {a: np.zeros(3, dtype=np.float32) for a in observations}


def flipped_factory(env):
    """The admittance baseline with the sign flipped: unstable, ends early."""
    policy = admittance_policy_factory(env)
    return lambda observations: {a: -action for a, action in policy(observations).items()}


@pytest.fixture(scope="module")
def recorded():
    recorders = {"admittance": Recorder(admittance_policy_factory), "hold still": Recorder(hold_still_factory),
                 "flipped": Recorder(flipped_factory)}
    contenders = [Contender(label, recorder, f"test {label}") for label, recorder in recorders.items()]
    return compare(contenders, seeds=SEEDS, progress=False, **SHORT), recorders


@pytest.fixture(scope="module")
def comparison(recorded):
    return recorded[0]


# ---------------------------------------------------------------------------- same starts
def test_every_contender_starts_from_the_same_states(recorded):
    comparison, recorders = recorded
    assert comparison.labels == ["admittance", "hold still", "flipped"]
    reference = comparison.contenders[0].episodes
    for result in comparison.contenders:
        assert [e.seed for e in result.episodes] == list(SEEDS)
        for mine, theirs in zip(result.episodes, reference):
            for name in ("position_error", "attitude_error", "pitch_yaw_error", "cable_tension"):
                np.testing.assert_array_equal(getattr(mine.trace, name)[0], getattr(theirs.trace, name)[0])
    first = {label: r.first_observations for label, r in recorders.items()}
    for index in range(len(SEEDS)):
        for agent in ("master", "slave"):
            for label in ("hold still", "flipped"):
                np.testing.assert_array_equal(first[label][index][agent], first["admittance"][index][agent])
    # ... and the seeds matter (distinct starts), and the policies do differ afterwards.
    starts = [e.trace.position_error[0] for e in reference]
    assert len(set(starts)) == len(SEEDS)
    finals = {r.label: r.episodes[0].final_position_error for r in comparison.contenders}
    assert len(set(finals.values())) == 3


def test_one_env_per_contender_and_one_policy_per_episode(recorded):
    _, recorders = recorded
    envs = []
    for recorder in recorders.values():
        assert len(recorder.envs) == len(SEEDS)                 # factory called once per episode
        assert len({id(env) for env in recorder.envs}) == 1     # on that contender's one env
        envs.append(recorder.envs[0])
    assert len({id(env) for env in envs}) == len(recorders)


def test_comparison_settings_come_from_the_env_config(comparison):
    assert comparison.scenario == "paper_regulation" and comparison.overrides == SHORT
    assert comparison.seeds == list(SEEDS) and comparison.held_out
    assert comparison.internal_force == 1.5 and comparison.time_limit == 2.0
    assert comparison.position_tolerance == 0.02
    assert comparison.attitude_tolerance == pytest.approx(math.radians(5.0))
    for result in comparison.contenders:
        assert all(e.steps == 100 for e in result.episodes if e.termination_reason is None)


def test_overrides_reach_the_env():
    comparison = compare([baseline_contender()], seeds=[10_000], progress=False, internal_force=0.7,
                         task__time_limit=0.2)
    assert comparison.internal_force == 0.7 and comparison.contenders[0].episodes[0].steps == 10
    assert comparison.contenders[0].source.startswith("admittance baseline")


# ---------------------------------------------------------------------------- summaries
def test_summaries_match_a_hand_computation(comparison):
    summaries = comparison.summaries()
    assert list(summaries) == comparison.labels
    for result in comparison.contenders:
        s, episodes = summaries[result.label], result.episodes
        position = [e.final_position_error for e in episodes]
        attitude = [e.final_attitude_error for e in episodes]
        returns = [e.episode_return for e in episodes]
        assert s.episodes == len(SEEDS)
        assert s.success_rate == pytest.approx(sum(e.success for e in episodes) / len(episodes))
        assert s.median_final_position_error == pytest.approx(np.median(position))
        assert s.p90_final_position_error == pytest.approx(np.percentile(position, 90))
        assert s.median_final_attitude_error == pytest.approx(np.median(attitude))
        assert s.p90_final_attitude_error == pytest.approx(np.percentile(attitude, 90))
        assert s.max_peak_tension == pytest.approx(max(e.peak_tension for e in episodes))
        assert s.mean_control_effort == pytest.approx(np.mean([e.control_effort for e in episodes]))
        assert s.mean_return == pytest.approx(np.mean(returns)) and s.std_return == pytest.approx(np.std(returns))
        reasons = [e.termination_reason for e in episodes if e.termination_reason is not None]
        assert s.terminations == {r: reasons.count(r) for r in sorted(set(reasons))}
    assert summaries["flipped"].terminated > 0 and summaries["admittance"].terminated == 0
    assert summaries["hold still"].mean_control_effort == 0.0


def hand_comparison(labels=("admittance", "learned | v2")) -> Comparison:
    return Comparison(scenario="paper_regulation", overrides={"task__time_limit": 1.0},
                      seeds=[10_000, 10_001, 10_002, 10_003], internal_force=1.5, position_tolerance=0.02,
                      attitude_tolerance=math.radians(5.0), time_limit=1.0,
                      contenders=[ContenderResult(label, f"source of {label}", list(HAND)) for label in labels])


def test_contender_summary_is_the_one_summary():
    """The metrics themselves are tested in test_analysis; here: compare uses them, under the old names too."""
    assert summarize_contender is summarize
    s = hand_comparison().contenders[0].summary()
    assert isinstance(s, Summary) and s == summarize(HAND)
    assert (s.episodes, s.successes, s.terminated) == (4, 2, 2)


# ---------------------------------------------------------------------------- tables
def test_text_table_has_one_aligned_row_per_contender(comparison):
    text = format_comparison(comparison)
    header, columns, rule, *rows = text.splitlines()
    assert "paper_regulation" in header and "t_L = +1.5 N" in header and "10000-10002" in header
    assert "(held out)" in header and "2 s episodes" in header and "task__time_limit=2.0" in header
    assert "< 0.02 m" in header and "< 5 deg" in header
    assert "att med [deg]" in columns and "pos p90 [m]" in columns and set(rule) == {"-"}
    summaries = comparison.summaries()
    for label, row in zip(comparison.labels, rows):
        s = summaries[label]
        assert row.startswith(label) and f"{s.successes}/{s.episodes}" in row
        assert f"{math.degrees(s.median_final_attitude_error):.2f}" in row       # degrees in the table
        assert f"{s.max_peak_tension:.2f}" in row
    assert all(f"{n} {reason}" in rows[2] for reason, n in summaries["flipped"].terminations.items())
    assert rows[0].rstrip().endswith("-")                          # the baseline ran to the time limit
    assert "sources:" in text and "flipped: test flipped" in text


def test_text_table_of_hand_made_results():
    text = format_comparison(hand_comparison())
    lines = text.splitlines()
    assert lines[0].startswith("== paper_regulation, t_L = +1.5 N -- 4 seeds 10000-10003 (held out), 1 s episodes")
    row = lines[3]
    cells = re.split(r"\s{2,}", row.strip())
    assert cells[:8] == ["admittance", "2/4", "0.0100", "0.2420", "3.44", "21.77", "2.00 (2/4)", "9.00"]
    assert cells[8:] == ["1.50e-01", "-5.00 ± 2.24", "1 cable_broken, 1 overspeed"]
    assert lines[4].startswith("learned | v2")
    # Columns line up: every row's success cell ends where the header's does.
    end = lines[1].index("success") + len("success")
    assert lines[3][end - 3:end] == "2/4" and lines[4][end - 3:end] == "2/4"


def test_header_says_when_seeds_are_not_held_out():
    comparison = hand_comparison()
    comparison.seeds = [3, 10_000]
    assert not comparison.held_out
    assert "NOT held out" in format_comparison(comparison).splitlines()[0]


def test_markdown_table_has_a_separator_and_one_row_per_contender():
    comparison = hand_comparison()
    text = format_comparison_markdown(comparison)
    caption, blank, header, separator, *rows, blank_2, flags = text.splitlines()
    assert caption.startswith("paper_regulation, t_L = +1.5 N") and "`task__time_limit=1.0`" in caption
    assert blank == blank_2 == "" and flags.startswith("Flags: admittance: flags unknown;")
    columns = header.count("|") - 1
    assert header.startswith("| contender | success |") and columns == 11
    assert re.fullmatch(r"\|(:?-{3,}:?\|)+", separator) and separator.count("|") - 1 == columns
    assert len(rows) == 2 and rows[0].startswith("| admittance | 2/4 |")
    assert rows[1].startswith("| learned \\| v2 | 2/4 |")        # a | in a label is escaped
    assert all(row.replace("\\|", "").count("|") - 1 == columns for row in rows)
    assert format_comparison_markdown(comparison, caption=False).splitlines()[0] == header


# ---------------------------------------------------------------------------- JSON
def test_json_round_trips_without_nan(comparison):
    for data in (comparison_to_dict(comparison), comparison_to_dict(hand_comparison())):
        loaded = json.loads(json.dumps(data, allow_nan=False))
        assert loaded == data
    data = json.loads(json.dumps(comparison_to_dict(hand_comparison()), allow_nan=False))
    assert data["seeds"] == [10_000, 10_001, 10_002, 10_003] and data["held_out"] is True
    assert data["attitude_tolerance"] == pytest.approx(math.radians(5.0))      # radians
    entry = data["contenders"][0]
    assert entry["label"] == "admittance" and entry["source"] == "source of admittance"
    assert entry["summary"]["median_final_attitude_error"] == pytest.approx(0.06)
    assert entry["summary"]["terminations"] == {"cable_broken": 1, "overspeed": 1}
    assert entry["episodes"][3]["final_position_error"] is None               # NaN -> null
    assert entry["episodes"][0]["convergence_time"] == 1.0
    assert "episodes" not in comparison_to_dict(hand_comparison(), include_episodes=False)["contenders"][0]
    traced = comparison_to_dict(comparison, include_traces=True)["contenders"][0]["episodes"][0]
    assert len(traced["trace"]["time"]) == 101


# ---------------------------------------------------------------------------- plot
def test_plot_writes_a_png(comparison, tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    pytest.importorskip("matplotlib")
    path = plot_comparison(comparison, tmp_path / "comparison.png", title="test")
    assert path == tmp_path / "comparison.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_plot_draws_one_curve_per_table_row(comparison, tmp_path, monkeypatch):
    """A learner's runs across training seeds are one curve over all their episodes; the rest one each."""
    from types import SimpleNamespace

    from cable_comanip_env.tools.plots import comparison_series

    first = comparison.contenders[0]
    runs = [SimpleNamespace(label=f"run {i}", episodes=list(first.episodes)) for i in range(3)]
    other = SimpleNamespace(label="other", episodes=list(first.episodes[:1]))
    empty = SimpleNamespace(label="no episodes", episodes=[])
    grouped = SimpleNamespace(scenario="paper_regulation", internal_force=1.5, seeds=comparison.seeds,
                              position_tolerance=0.02, attitude_tolerance=0.087,
                              contenders=[other, runs[0], empty, runs[1], runs[2]],
                              groups=[SimpleNamespace(label="ppo shared", members=runs)])
    series = comparison_series(grouped)
    assert [label for label, _ in series] == ["other", "ppo shared (3 runs)"]
    assert len(series[1][1]) == 3 * len(first.episodes)
    assert [label for label, _ in comparison_series(comparison)] == comparison.labels  # no groups: one each
    monkeypatch.setenv("MPLBACKEND", "Agg")
    pytest.importorskip("matplotlib")
    many = SimpleNamespace(**{**vars(grouped), "contenders": [SimpleNamespace(label=f"c{i}", episodes=first.episodes)
                                                              for i in range(12)], "groups": []})
    for name, target in (("grouped.png", grouped), ("many.png", many)):
        path = plot_comparison(target, tmp_path / name)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib_says_how_to_install_it(monkeypatch, tmp_path):
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)     # import matplotlib -> ImportError
    with pytest.raises(ImportError, match=re.escape('pip install "cable-comanip-env[eval]"')):
        plot_comparison(hand_comparison(), tmp_path / "x.png")


# ---------------------------------------------------------------------------- bad input
def never_called(env):
    raise AssertionError("no episode may run when the input is bad")


@pytest.mark.parametrize("contenders, seeds, overrides, error, fragment", [
    ([Contender("a", never_called), Contender("a", never_called)], SEEDS, {}, ValueError, "duplicate"),
    ([], SEEDS, {}, ValueError, "contenders is empty"),
    ([Contender("", never_called)], SEEDS, {}, ValueError, "non-empty"),
    ([Contender("a", None)], SEEDS, {}, ValueError, "not callable"),
    ([Contender("a", never_called)], [], {}, ValueError, "seeds is empty"),
    ([Contender("a", never_called)], [10_000, -1], {}, ValueError, ">= 0"),
    ([Contender("a", never_called)], [10_000, 10_000], {}, ValueError, "more than once"),
    ([Contender("a", never_called)], SEEDS, {"task__time_limt": 2.0}, ConfigError, "time_limt"),
    ([Contender("a", never_called)], SEEDS, {"task__time_limit": -1.0}, ConfigError, "time_limit"),
])
def test_bad_input_fails_before_any_episode(contenders, seeds, overrides, error, fragment):
    with pytest.raises(error, match=re.escape(fragment)):
        compare(contenders, seeds=seeds, progress=False, **overrides)


def test_unknown_scenario_is_a_config_error():
    with pytest.raises(ConfigError, match="no_such_scenario"):
        compare([baseline_contender()], scenario="no_such_scenario", seeds=SEEDS, progress=False)


# ---------------------------------------------------------------------------- seed contract
def test_held_out_seeds_are_the_analysis_contract():
    assert HELD_OUT_SEEDS == seed_contract.HELD_OUT_SEEDS == tuple(range(10_000, 10_020))
    assert FIRST_HELD_OUT_SEED == seed_contract.FIRST_HELD_OUT_SEED == 10_000
    assert compare([baseline_contender()], seeds=[10_000], progress=False, task__time_limit=0.1).held_out


# ---------------------------------------------------------------------------- out-of-distribution starts
def test_ood_starts_lie_outside_the_training_distribution_and_inside_its_widened_box():
    from cable_comanip_env.core.config import load_config

    config = load_config("paper_regulation")
    task, dist = config.task, config.task.initial_state
    r = np.asarray(dist.position_range)
    angles = np.array([dist.roll_range, dist.pitch_range, dist.yaw_range])
    for seed in range(10_000, 10_200):
        start = seed_contract.ood_start(config, seed)
        offset = start["load_position"] - np.asarray(task.target_position)
        turn = np.abs(start["load_rpy"] - np.asarray(task.target_rpy))
        assert (np.abs(offset) > r).any() and (np.abs(offset) <= seed_contract.OOD_FACTOR * r + 1e-12).all()
        varied = angles > 0
        assert (turn[varied] >= angles[varied]).all()
        assert (turn[varied] <= seed_contract.OOD_FACTOR * angles[varied]).all()
        assert (turn[~varied] == 0).all()  # roll: training never varies it
    again = seed_contract.ood_start(config, 10_003)
    np.testing.assert_array_equal(again["load_position"], seed_contract.ood_start(config, 10_003)["load_position"])
    with pytest.raises(ValueError, match="fixed pose"):
        seed_contract.ood_start(load_config("paper_regulation", task__start_position=[0.3, 0.3, 0.2],
                                                   task__start_rpy=[0.0, 0.3, 0.4]), 10_000)


def test_compare_on_ood_starts_gives_every_contender_the_same_far_start():
    contenders = [Contender("admittance", Recorder(admittance_policy_factory), "test"),
                  Contender("hold still", Recorder(hold_still_factory), "test")]
    ood = compare(contenders, seeds=SEEDS, progress=False, starts="ood", **SHORT)
    held = compare([Contender("admittance", admittance_policy_factory, "test")], seeds=SEEDS, progress=False,
                   **SHORT)
    assert ood.starts == "ood" and "out-of-distribution" in format_comparison(ood)
    assert comparison_to_dict(ood)["starts"] == "ood" and comparison_to_dict(held)["starts"] == "held-out"
    first = [e.trace.position_error[0] for e in ood.contenders[0].episodes]
    assert first == [e.trace.position_error[0] for e in ood.contenders[1].episodes]
    # farther than the held-out draws of the same seeds (outside the 0.3 m training box)
    assert min(first) > 0.3 and np.median(first) > np.median([e.trace.position_error[0]
                                                              for e in held.contenders[0].episodes])
    with pytest.raises(ValueError, match="starts"):
        compare(contenders, seeds=SEEDS, progress=False, starts="far", **SHORT)

"""cable-comanip bench: every loop of the speed goals in one report (no timings asserted)."""

import json

import numpy as np

import pytest

from cable_comanip_env.tools import bench

# The tests share a costly module-scoped fixture (the bench report): one xdist worker runs
# them all, so it is built once per suite, not once per worker (pyproject's --dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_bench")


@pytest.fixture(scope="module")
def report():
    return bench.run_bench(steps=40, repeats=2, warmup=5, seed=3, time_limit=0.5)


def test_every_loop_is_timed(report):
    assert list(report.timings) == ["raw", "parallel", "aec", "quadrotor", "view", "baseline_episode"]
    for timing in report.timings.values():
        assert len(timing.seconds) == 2 and all(s > 0.0 for s in timing.seconds)


def test_the_view_loop_restarts_its_episodes(report):
    # 40 steps of a 25-step episode: the view restarts at least once, as the parallel env does.
    assert report.timings["view"].episodes >= 2


def test_baseline_episodes_last_sixty_seconds_whatever_the_time_limit(report):
    baseline = report.timings["baseline_episode"]
    # one whole 60-s episode (3000 control steps of 0.02 s) covers the 40 steps asked for
    assert baseline.episodes == 1 and baseline.steps == 3000
    assert report.settings["baseline_episode_seconds"] == 60.0
    assert report.real_time_factor("baseline_episode") == pytest.approx(
        baseline.steps * 0.02 / baseline.best_seconds)


def test_the_json_form_keeps_its_keys_and_adds_the_new_ratios(report):
    data = json.loads(json.dumps(report.to_dict()))
    for key in ("machine", "settings", "timings", "ratio_parallel_to_raw", "ratio_aec_to_raw"):
        assert key in data
    assert data["ratio_view_to_raw"] == pytest.approx(report.ratio("view"))
    assert data["real_time_factor_baseline_episode"] == pytest.approx(report.real_time_factor("baseline_episode"))
    assert data["timings"]["view"]["steps"] == 40


def test_the_text_form_shows_every_ratio(report):
    text = bench.format_bench(report)
    assert "ratio env/raw = " in text and "ratio view/raw = " in text
    assert "x real time (60-s episodes" in text
    assert "baseline_episode" in text


def test_reports_of_the_four_original_loops_still_format():
    full = bench.run_bench(steps=5, repeats=1, warmup=0)
    old = bench.BenchReport(full.machine, full.settings,
                            {k: v for k, v in full.timings.items() if k in ("raw", "parallel", "aec", "quadrotor")})
    assert "view/raw" not in bench.format_bench(old)
    assert "ratio_view_to_raw" not in old.to_dict()


def test_the_batched_loops_actions_come_in_antithetic_pairs():
    from cable_comanip_env.tools.bench_batched import antithetic_actions

    actions = antithetic_actions(("master", "slave"), 4, 7, 0.1, seed=0)
    assert len(actions) == 7
    for k in range(0, 6, 2):
        for agent in ("master", "slave"):
            even, odd = actions[k][agent], actions[k + 1][agent]
            assert even.shape == (4, 3) and even.dtype == np.float32 and np.all(np.abs(even) <= 0.1)
            np.testing.assert_array_equal(odd, -even)
            assert not np.array_equal(even, actions[k + 2][agent])  # each pair is a new draw


def test_six_robots_hover_through_the_batched_loop_without_an_episode_ending():
    """The batched loop compares with a bare batch that never resets: its actions must not end
    an episode (independent draws of 2 % of the range drive six robots into each other)."""
    from cable_comanip_env.tools.bench_batched import format_batched, time_configuration

    timing = time_configuration(8, 1, steps=200, repeats=1, num_robots=6)
    assert timing.episodes == 0
    assert format_batched([timing]).splitlines()[0].endswith("| episodes ended |")

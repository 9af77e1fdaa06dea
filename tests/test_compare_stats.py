"""The comparison's statistics across training seeds, the contenders' flags and torch's threads."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cable_comanip_env.learning.hyperparams import ENV_KINDS
from cable_comanip_env.tools import cli
from cable_comanip_env.tools import compare as compare_module
from cable_comanip_env.tools.compare import (
    BASELINE_FLAGS,
    LEARNER_FLAGS,
    SEED_METRICS,
    Contender,
    ContenderFlags,
    baseline_contender,
    compare,
    comparison_to_dict,
    format_comparison,
    format_comparison_markdown,
    group_contenders,
    learned_contender,
    learner_flags,
    run_info,
    seed_interval,
    t_quantile,
    torch_threads,
)
from cable_comanip_env.tools.evaluate import admittance_policy_factory

SEEDS = (10_000, 10_001)
SHORT = {"task__time_limit": 1.0}  # 50 steps per episode


# ---------------------------------------------------------------------------- Student t
@pytest.mark.parametrize("probability, df, expected", [
    (0.975, 1, 12.706204736),     # two-sided 95 %, 2 runs
    (0.975, 2, 4.302652730),      # 3 runs
    (0.975, 4, 2.776445105),
    (0.975, 9, 2.262157163),
    (0.975, 29, 2.045229642),     # 30 runs
    (0.95, 10, 1.812461123),      # one-sided 95 % / two-sided 90 %
    (0.995, 3, 5.840909310),      # two-sided 99 %
])
def test_t_quantile_matches_the_tables(probability, df, expected):
    assert t_quantile(probability, df) == pytest.approx(expected, abs=1e-8)


@pytest.mark.parametrize("probability, df, fragment", [
    (1.0, 3, "(0, 1)"), (0.0, 3, "(0, 1)"), (0.975, 0, ">= 1"), (0.975, 2.5, ">= 1"), (0.975, True, ">= 1")])
def test_t_quantile_refuses_bad_arguments(probability, df, fragment):
    with pytest.raises(ValueError, match=re.escape(fragment)):
        t_quantile(probability, df)


def test_seed_interval_by_hand():
    interval = seed_interval([0.02, 0.01, 0.03])
    # mean 0.02, s = 0.01, half-width t(0.975, 2) s / sqrt(3) = 4.302653 * 0.01 / 1.732051 = 0.0248414
    assert interval.mean == pytest.approx(0.02) and interval.std == pytest.approx(0.01)
    assert interval.low == pytest.approx(0.02 - 0.0248414, abs=1e-7)
    assert interval.high == pytest.approx(0.02 + 0.0248414, abs=1e-7)
    assert interval.n == 3 and interval.confidence == 0.95 and interval.values == (0.02, 0.01, 0.03)


def test_seed_interval_is_clipped_to_the_metric_range_and_skips_missing_values():
    rate = seed_interval([1.0, 0.9, 0.8], low=0.0, high=1.0)
    assert rate.mean == pytest.approx(0.9) and rate.high == 1.0            # 0.9 + 0.248 clipped
    assert rate.low == pytest.approx(0.9 - t_quantile(0.975, 2) * 0.1 / math.sqrt(3))
    times = seed_interval([10.0, None, 14.0, math.nan])                    # runs that never converged
    assert times.n == 2 and times.mean == 12.0
    assert times.high - times.mean == pytest.approx(12.706204736 * math.sqrt(8.0) / math.sqrt(2.0))
    assert math.isnan(times.values[1]) and math.isnan(times.values[3])
    one = seed_interval([0.5])
    assert one.mean == 0.5 and one.n == 1 and math.isnan(one.low) and math.isnan(one.high) and math.isnan(one.std)
    none = seed_interval([None, math.inf])
    assert none.n == 0 and math.isnan(none.mean)
    assert json.dumps(none.to_dict(), allow_nan=False)                     # NaN -> null
    wider = seed_interval([0.02, 0.01, 0.03], confidence=0.99)
    assert wider.high - wider.low > seed_interval([0.02, 0.01, 0.03]).high - seed_interval([0.02, 0.01, 0.03]).low
    with pytest.raises(ValueError, match="confidence"):
        seed_interval([1.0, 2.0], confidence=95)


# ---------------------------------------------------------------------------- flags
def test_every_learner_kind_has_flags_and_they_follow_the_definitions():
    assert set(LEARNER_FLAGS) == set(ENV_KINDS)
    for kind in ("slave-only", "master-only"):      # the partner robot runs the (local) baseline
        flags = LEARNER_FLAGS[kind]
        assert flags.communication_less and flags.uses_baseline and flags.partner_baseline
    assert LEARNER_FLAGS["shared"].communication_less and not LEARNER_FLAGS["shared"].uses_baseline
    assert not LEARNER_FLAGS["centralized"].communication_less and not LEARNER_FLAGS["centralized"].uses_baseline
    assert BASELINE_FLAGS.communication_less and BASELINE_FLAGS.uses_baseline and not BASELINE_FLAGS.partner_baseline
    assert baseline_contender().flags is BASELINE_FLAGS
    residual = ContenderFlags(True, "residual")
    assert residual.uses_baseline and not residual.partner_baseline
    assert residual.to_dict() == {"communication_less": True, "uses_baseline": True, "partner_baseline": False,
                                  "baseline_role": "residual"}
    with pytest.raises(ValueError, match="baseline_role"):
        ContenderFlags(True, "sometimes")
    with pytest.raises(ValueError, match="no row in LEARNER_FLAGS"):
        learner_flags("qmix")  # no such learner


class FakeRun:
    """What learned_contender reads of a loaded run (a TrainedRun): label, path, settings, policy_factory."""

    def __init__(self, path, env="slave-only", seed=0, algo="ppo", **settings):
        self.path = Path(path)
        self.label = f"{algo} {env} ({self.path.name})"
        self.settings = {"env": env, "algo": algo, "seed": seed, "timesteps": 1000, "scenario": "paper_regulation",
                         "overrides": {}, "hyperparams_file": f"/somewhere/{seed}/ppo.yaml",
                         "hyperparams": {"n_envs": 4, "learning_rate": 3e-4}, **settings}
        self.factory_calls = 0

    def policy_factory(self, env):
        """The baseline, slightly detuned per seed so that the runs differ."""
        self.factory_calls += 1
        policy = admittance_policy_factory(env)
        scale = 1.0 + 0.05 * self.settings["seed"]
        return lambda observations: {a: scale * np.asarray(u) for a, u in policy(observations).items()}


def test_learned_contender_carries_flags_and_run_info(tmp_path):
    contender = learned_contender(FakeRun(tmp_path / "a", env="centralized", seed=3))
    assert contender.flags == LEARNER_FLAGS["centralized"] and contender.source == str(tmp_path / "a")
    assert contender.run.learner == "centralized" and contender.run.training_seed == 3
    assert contender.run.checkpoint == "final" and contender.label == "ppo centralized (a)"
    (tmp_path / "b" / "best").mkdir(parents=True)
    (tmp_path / "b" / "train.yaml").write_text("env: shared\n")
    best = learned_contender(FakeRun(tmp_path / "b" / "best", env="shared"))
    assert best.run.checkpoint == "best" and best.run.name == "ppo shared (best)"
    assert run_info({"algo": "ppo"}) is None                      # not a training run: never grouped


# ---------------------------------------------------------------------------- grouping
def test_runs_equal_but_for_the_seed_are_one_learner(tmp_path):
    runs = [FakeRun(tmp_path / f"s{seed}", seed=seed) for seed in (0, 1, 2)]
    others = [FakeRun(tmp_path / "lr", seed=0, hyperparams={"n_envs": 4, "learning_rate": 1e-4}),
              FakeRun(tmp_path / "shared0", env="shared", seed=0), FakeRun(tmp_path / "shared1", env="shared", seed=1),
              FakeRun(tmp_path / "long", seed=1, timesteps=2000)]
    contenders = [baseline_contender(), *map(learned_contender, runs), *map(learned_contender, others)]
    assert group_contenders(contenders) == [[1, 2, 3], [5, 6]]
    # the hyperparameter file's path does not matter, its content does
    assert len({c.run.group_key for c in contenders[1:4]}) == 1
    (tmp_path / "s0" / "best").mkdir(parents=True)
    (tmp_path / "s0" / "train.yaml").write_text("env: slave-only\n")
    best = learned_contender(FakeRun(tmp_path / "s0" / "best", seed=0))
    assert group_contenders([*contenders[1:4], best]) == [[0, 1, 2]]  # best/ is another policy


def test_the_same_seed_twice_in_a_group_is_refused_before_any_episode(tmp_path, monkeypatch):
    monkeypatch.setattr(compare_module, "rollouts", lambda *a, **k: pytest.fail("an episode ran"))
    twins = [learned_contender(FakeRun(tmp_path / name, seed=4)) for name in ("a", "copy_of_a")]
    with pytest.raises(ValueError, match=r"same training seed 4.*--no-group"):
        compare(twins, seeds=SEEDS, progress=False, **SHORT)
    monkeypatch.undo()
    assert compare(twins, seeds=[10_000], progress=False, group=False, task__time_limit=0.1).groups == []


@pytest.fixture(scope="module")
def grouped(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    runs = [FakeRun(root / f"seed{seed}", seed=seed) for seed in (0, 1, 2)]
    contenders = [baseline_contender(), *(learned_contender(run) for run in runs)]
    return compare(contenders, seeds=SEEDS, progress=False, **SHORT), runs


def test_a_group_holds_the_mean_and_interval_of_its_runs(grouped):
    comparison, runs = grouped
    assert [c.label for c in comparison.contenders] == ["admittance", *(run.label for run in runs)]
    assert [c.label for c in comparison.ungrouped] == ["admittance"]
    (group,) = comparison.groups
    assert group.label == "ppo slave-only" and group.training_seeds == [0, 1, 2]
    assert group.flags == LEARNER_FLAGS["slave-only"]
    summaries = [c.summary() for c in comparison.contenders[1:]]
    statistics = group.statistics()
    assert list(statistics) == [name for name, _, _ in SEED_METRICS]
    for name, low, high in SEED_METRICS:
        values = [getattr(s, name) for s in summaries]
        assert statistics[name] == seed_interval(values, 0.95, low, high)
    position = [s.median_final_position_error for s in summaries]
    assert len(set(position)) == 3                                   # the runs differ ...
    half = t_quantile(0.975, 2) * np.std(position, ddof=1) / math.sqrt(3)
    assert statistics["median_final_position_error"].mean == pytest.approx(np.mean(position))
    assert statistics["median_final_position_error"].high == pytest.approx(np.mean(position) + half)


def test_group_table_json_and_markdown(grouped):
    comparison, runs = grouped
    text = format_comparison(comparison)
    assert "across training seeds" in text and "95% Student-t interval" in text
    group_line = next(line for line in text.splitlines() if line.startswith("ppo slave-only"))
    mean = comparison.groups[0].statistics()["median_final_position_error"]
    assert "3 (0, 1, 2)" in group_line and f"{mean.mean:.4f} [{mean.low:.4f}, {mean.high:.4f}]" in group_line
    assert group_line.rstrip().endswith("yes  partner")
    assert not any(line.startswith(runs[0].label) for line in text.splitlines())  # per-run rows: JSON only
    assert "[communication-less, is the baseline]" in text
    assert "[communication-less, baseline partner robot]" in text
    data = json.loads(json.dumps(comparison_to_dict(comparison), allow_nan=False))
    assert [c["label"] for c in data["contenders"]] == comparison.labels          # every run's own row
    assert data["contenders"][0]["communication_less"] is True and data["contenders"][0]["uses_baseline"] is True
    assert data["contenders"][0]["run"] is None
    assert data["contenders"][1]["partner_baseline"] is True and data["contenders"][1]["run"]["training_seed"] == 0
    (entry,) = data["groups"]
    assert entry["members"] == [run.label for run in runs] and entry["training_seeds"] == [0, 1, 2]
    assert entry["communication_less"] is True and entry["uses_baseline"] is True and entry["runs"] == 3
    assert entry["statistics"]["success_rate"]["n"] == 3
    markdown = format_comparison_markdown(comparison)
    assert "| ppo slave-only | 3 (0, 1, 2) |" in markdown and markdown.rstrip().endswith(".")
    assert "Flags: admittance: communication-less, is the baseline;" in markdown


def test_unknown_flags_are_null_in_the_json():
    comparison = compare([Contender("custom", admittance_policy_factory)], seeds=[10_000], progress=False,
                         task__time_limit=0.1)
    entry = comparison_to_dict(comparison)["contenders"][0]
    assert entry["communication_less"] is None and entry["uses_baseline"] is None and entry["run"] is None
    assert "[flags unknown]" in format_comparison(comparison)


# ---------------------------------------------------------------------------- torch threads
def test_compare_runs_with_one_torch_thread_and_restores_the_setting():
    torch = pytest.importorskip("torch")
    seen = []

    def factory(env):
        seen.append(torch.get_num_threads())
        return admittance_policy_factory(env)

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        compare([Contender("records threads", factory)], seeds=SEEDS, progress=False, task__time_limit=0.1)
        assert seen == [1, 1]
        assert torch.get_num_threads() == 2                       # restored afterwards
        compare([Contender("records threads", factory)], seeds=[10_000], progress=False, torch_threads=None,
                task__time_limit=0.1)
        assert seen[-1] == 2                                      # None: torch left alone
        with torch_threads(1):
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="torch_threads"):
            compare([baseline_contender()], seeds=[10_000], progress=False, torch_threads=bad)


def test_cli_limits_torch_before_loading_runs_and_groups_them(tmp_path, monkeypatch, capsys):
    torch = pytest.importorskip("torch")
    policies = pytest.importorskip("cable_comanip_env.learning.policies")
    loaded = []

    def load_run(path, trust=False):
        loaded.append(torch.get_num_threads())
        return FakeRun(path, seed=int(Path(path).name[-1]))

    monkeypatch.setattr(policies, "load_run", load_run)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        argv = ["compare", str(tmp_path / "seed0"), str(tmp_path / "seed1"), "--episodes", "2", "--set",
                "task.time_limit=0.5", "--no-progress", "--json", str(tmp_path / "out.json")]
        assert cli.main(argv) == 0
        assert loaded == [1, 1]
        out = capsys.readouterr().out
        assert "across training seeds" in out and "note: 2 episodes per contender" in out
        data = json.loads((tmp_path / "out.json").read_text())
        assert data["torch_threads"] == 1 and data["seeds"] == [10_000, 10_001] and len(data["groups"]) == 1
        assert cli.main([*argv, "--no-group", "--threads", "2"]) == 0
        assert loaded[-2:] == [2, 2]
        data = json.loads((tmp_path / "out.json").read_text())
        assert data["groups"] == [] and data["torch_threads"] == 2
        assert "across training seeds" not in capsys.readouterr().out
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("argv, fragment", [
    (["compare", "--episodes", "0"], "must be >= 1"),
    (["compare", "--episodes", "2", "--seeds", "3"], "not allowed with argument"),
    (["compare", "--threads", "0"], "must be >= 1"),
    (["compare", "--variants", "nominal"], "give --robustness too"),
])
def test_bad_compare_options_exit_2(argv, fragment, capsys, monkeypatch):
    monkeypatch.setattr(compare_module, "rollouts", lambda *a, **k: pytest.fail("an episode ran"))
    try:
        code = cli.main([*argv, "--no-progress"])
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    assert code == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1

"""The robustness set: what each variant changes, the table, JSON, Markdown, the CLI and bad input."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from cable_comanip_env.core.config import load_config
from cable_comanip_env.tools import cli
from cable_comanip_env.tools import compare as compare_module
from cable_comanip_env.tools.compare import Contender, baseline_contender, compare, run_info, t_quantile
from cable_comanip_env.tools.evaluate import admittance_policy_factory
from cable_comanip_env.tools.robustness import (
    VARIANTS,
    format_robustness,
    format_robustness_markdown,
    robustness_to_dict,
    run_robustness,
    select_variants,
)

SEEDS = (10_000, 10_001)
SHORT = {"task__time_limit": 1.0}


def variant_config(name, scenario="paper_regulation", **overrides):
    base = load_config(scenario, **overrides)
    (variant,) = select_variants([name])
    return base, load_config(base, **variant.overrides(base))


# ---------------------------------------------------------------------------- the set
def test_the_set_covers_the_issue_and_every_variant_builds():
    names = [v.name for v in VARIANTS]
    assert len(set(names)) == len(names)
    assert {"nominal", "observation_noise", "load_mass_+20", "load_mass_-20", "controller_mass_+20",
            "controller_anchors", "internal_force_0.5", "internal_force_1.5", "internal_force_3", "uncertainty",
            "wrench", "gusts", "quadrotor"} <= set(names)
    for variant in VARIANTS:
        assert variant.description
        base, config = variant_config(variant.name)
        assert (config == base) == (variant.name in ("nominal", "internal_force_1.5")), variant.name


def test_plant_variants_change_the_plant_not_the_controllers_belief():
    base, heavier = variant_config("load_mass_+20")
    assert heavier.load.mass == pytest.approx(1.2 * base.load.mass)
    np.testing.assert_allclose(heavier.load.inertia, 1.2 * np.array(base.load.inertia))
    assert heavier.controller_model().load_mass == base.load.mass          # believes the configured load
    assert heavier.controller_model().anchors == base.controller_model().anchors
    _, lighter = variant_config("load_mass_-20")
    assert lighter.load.mass == pytest.approx(0.8 * base.load.mass)
    assert lighter.controller_model().load_mass == base.load.mass


def test_model_error_variants_change_the_belief_not_the_plant():
    base, mass = variant_config("controller_mass_+20")
    assert mass.plant_model() == base.plant_model()
    assert mass.controller_model().load_mass == pytest.approx(1.2 * base.load.mass)
    _, anchors = variant_config("controller_anchors")
    assert anchors.plant_model() == base.plant_model()
    moved = np.array(anchors.controller_model().anchors) - np.array(base.plant_model().anchors)
    # each anchor moved by 0.2 |Lb_1| along [+-1, 1, 1]/sqrt(3)
    np.testing.assert_allclose(np.linalg.norm(moved, axis=1), 0.2 * 0.433)
    np.testing.assert_allclose(moved[0], 0.2 * 0.433 * np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0))
    np.testing.assert_allclose(moved[1], 0.2 * 0.433 * np.array([-1.0, 1.0, 1.0]) / math.sqrt(3.0))


def test_uncertainty_is_the_tech_reports_vi_b_on_the_scenario():
    base, config = variant_config("uncertainty")
    np.testing.assert_allclose(config.plant_model().anchors, [[0.5, 0.01, 0.02], [-0.47, 0.02, 0.03]])
    belief = config.controller_model()
    np.testing.assert_allclose(belief.anchors, base.plant_model().anchors)          # believes the nominal ones
    assert belief.load_mass == pytest.approx(1.08) and belief.rest_length == pytest.approx((1.05, 1.05))
    assert config.plant_model().rest_length == base.plant_model().rest_length
    noise = config.task.observation_noise
    assert (noise.position, noise.velocity, noise.force) == (0.005, 0.01, 0.01)


def test_the_other_variants_set_what_they_say():
    paper_noise = load_config("paper_noise").task.observation_noise
    assert variant_config("observation_noise")[1].task.observation_noise == paper_noise
    for name, force in (("internal_force_0.5", 0.5), ("internal_force_1.5", 1.5), ("internal_force_3", 3.0)):
        assert variant_config(name, internal_force=0.7)[1].task.internal_force == force
    assert variant_config("wrench")[1].disturbances.load_force == (0.0, 0.0, -0.5)
    gusts = variant_config("gusts")[1].disturbances
    assert (gusts.gust_rate, gusts.gust_force, gusts.gust_duration) == (0.2, 0.3, 0.5)
    assert variant_config("quadrotor")[1].robot_model.value == "quadrotor"
    # variants are relative to the scenario with the user's overrides: 20 % of *that* load
    assert variant_config("load_mass_+20", load={"mass": 2.0})[1].load.mass == pytest.approx(2.4)


@pytest.mark.parametrize("names, fragment", [
    (["nominal", "windy"], "unknown robustness variant 'windy'"),
    (["nominal", "nominal"], "more than once"),
    ([], "no robustness variant"),
])
def test_bad_variant_selections(names, fragment):
    with pytest.raises(ValueError, match=re.escape(fragment)):
        select_variants(names)


# ---------------------------------------------------------------------------- running
def hold_still_factory(env):
    return lambda observations: {a: np.zeros(3, dtype=np.float32) for a in observations}


@pytest.fixture(scope="module")
def result():
    contenders = [baseline_contender(), Contender("hold still", hold_still_factory, "test")]
    return run_robustness(contenders, seeds=SEEDS, variants=["nominal", "load_mass_+20", "internal_force_3"],
                          progress=False, **SHORT)


def test_each_variant_is_a_comparison_on_its_config(result):
    assert [v.variant.name for v in result.variants] == ["nominal", "load_mass_+20", "internal_force_3"]
    assert result.labels == ["admittance", "hold still"] and result.seeds == list(SEEDS)
    for variant in result.variants:
        comparison = variant.comparison
        assert comparison.scenario == "paper_regulation" and comparison.seeds == list(SEEDS)
        assert comparison.groups == [] and comparison.time_limit == 1.0
    assert result.variants[2].comparison.internal_force == 3.0
    # the nominal row is exactly a plain comparison, and a variant is that comparison on its overrides
    plain = compare([baseline_contender()], seeds=SEEDS, progress=False, **SHORT)
    assert result.variants[0].comparison.contenders[0].summary() == plain.contenders[0].summary()
    heavier = compare([baseline_contender()], seeds=SEEDS, progress=False, **SHORT,
                      **result.variants[1].overrides)
    assert result.variants[1].comparison.contenders[0].summary() == heavier.contenders[0].summary()
    assert heavier.contenders[0].summary() != plain.contenders[0].summary()


def test_table_markdown_and_json(result):
    text = format_robustness(result)
    lines = text.splitlines()
    assert lines[0].startswith("== robustness on paper_regulation -- 2 seeds 10000-10001 (held out)")
    assert lines[2].split() == ["variant", "admittance", "hold", "still"] and set(lines[3]) == {"-"}
    for line, variant in zip(lines[4:7], result.variants):
        s = variant.comparison.contenders[0].summary()
        assert line.startswith(variant.variant.name)
        assert f"{s.successes}/2  {s.median_final_position_error:.4f}  " \
               f"{math.degrees(s.median_final_attitude_error):.2f}" in line
    assert "variants:" in text and "load_mass_+20: the load 20 % heavier" in text
    markdown = format_robustness_markdown(result)
    rows = [line for line in markdown.splitlines() if line.startswith("| `")]
    assert len(rows) == 3 and all(row.count("|") == 4 for row in rows)
    assert "| variant | admittance | hold still |" in markdown
    data = json.loads(json.dumps(robustness_to_dict(result), allow_nan=False))
    assert data["seeds"] == list(SEEDS) and data["held_out"] is True
    assert data["contenders"][0]["label"] == "admittance" and data["contenders"][0]["uses_baseline"] is True
    assert data["contenders"][1]["communication_less"] is None
    variant = data["variants"][1]
    assert variant["name"] == "load_mass_+20" and variant["overrides"]["load"]["mass"] == pytest.approx(1.08)
    summary = result.variants[1].comparison.contenders[1].summary()
    assert variant["results"]["hold still"]["successes"] == summary.successes
    assert variant["results"]["hold still"]["median_final_position_error"] == \
        pytest.approx(summary.median_final_position_error)


def detuned(seed):
    """A fake training run of seed `seed`: the baseline with its commands scaled by 1 + 0.05 seed."""
    def factory(env):
        policy = admittance_policy_factory(env)
        return lambda observations: {a: (1.0 + 0.05 * seed) * np.asarray(u) for a, u in policy(observations).items()}
    settings = {"env": "master-only", "algo": "ppo", "seed": seed, "timesteps": 10}
    return Contender(f"run {seed}", factory, f"runs/{seed}", run=run_info(settings))


def test_runs_of_one_learner_make_one_column_of_means():
    contenders = [baseline_contender(), detuned(0), detuned(1), detuned(2)]
    result = run_robustness(contenders, seeds=SEEDS, variants=["wrench"], progress=False, task__time_limit=0.5)
    assert result.columns == ["admittance", "ppo master-only"] and result.labels[1:] == ["run 0", "run 1", "run 2"]
    (variant,) = result.variants
    (group,) = variant.comparison.groups
    statistics = group.statistics()
    line = format_robustness(result).splitlines()[5]
    position = statistics["median_final_position_error"]
    assert line.startswith("wrench") and f"{position.mean:.4f}" in line
    rates = [m.summary().success_rate for m in group.members]
    mean = 2 * np.mean(rates)
    assert f"{mean:.1f}/2" in line
    half = 2 * t_quantile(0.975, 2) * np.std(rates, ddof=1) / math.sqrt(3)
    assert f"[{max(0.0, mean - half):.1f}, {min(2.0, mean + half):.1f}]" in line
    assert "for runs of one learner" in format_robustness(result)
    data = json.loads(json.dumps(robustness_to_dict(result), allow_nan=False))
    assert data["variants"][0]["groups"][0]["members"] == ["run 0", "run 1", "run 2"]
    assert set(data["variants"][0]["results"]) == {"admittance", "run 0", "run 1", "run 2"}
    ungrouped = run_robustness(contenders, seeds=[10_000], variants=["nominal"], progress=False, group=False,
                               task__time_limit=0.2)
    assert ungrouped.columns == ["admittance", "run 0", "run 1", "run 2"]
    with pytest.raises(ValueError, match="same training seed"):
        twin = detuned(1)
        twin.label = "copy of run 1"
        run_robustness([detuned(1), twin], seeds=[10_000], progress=False)


def test_bad_input_fails_before_any_episode(monkeypatch):
    monkeypatch.setattr(compare_module, "rollouts", lambda *a, **k: pytest.fail("an episode ran"))
    with pytest.raises(ValueError, match="unknown robustness variant"):
        run_robustness([baseline_contender()], seeds=SEEDS, variants=["nominal", "typo"], progress=False)
    with pytest.raises(ValueError, match="seeds is empty"):
        run_robustness([baseline_contender()], seeds=[], progress=False)
    with pytest.raises(ValueError, match="time_limt"):
        run_robustness([baseline_contender()], seeds=SEEDS, progress=False, task__time_limt=1.0)
    with pytest.raises(ValueError, match="time_limit"):
        run_robustness([baseline_contender()], seeds=SEEDS, progress=False, task__time_limit=0.0)


# ---------------------------------------------------------------------------- CLI
def exit_code(argv):
    try:
        return cli.main(argv)
    except SystemExit as exit_:
        return int(exit_.code or 0)


@pytest.mark.parametrize("argv, fragment", [
    (["--variants", "windy"], "unknown robustness variant 'windy'"),
    (["--plot", "x.png"], "does not go with --robustness"),
    (["--episodes", "0"], "must be >= 1"),
    (["--markdown", "/no/such/dir/x.md"], "--markdown"),
    (["--markdown", "."], "is a directory"),           # a run directory after --markdown is not its file
])
def test_cli_bad_input_exits_2_before_any_episode(argv, fragment, capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(compare_module, "rollouts", lambda *a, **k: pytest.fail("an episode ran"))
    monkeypatch.chdir(tmp_path)
    assert exit_code(["compare", "--robustness", *argv, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_robustness_with_a_shipped_run(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from cable_comanip_env.learning.pretrained import pretrained_runs  # the shipped runs need the train extra

    markdown, out_json = tmp_path / "robustness.md", tmp_path / "robustness.json"
    argv = ["compare", "--robustness", "--variants", "nominal", "quadrotor", "--episodes", "2", "--set",
            "task.time_limit=0.5", "--no-progress", "--markdown", str(markdown), "--json", str(out_json),
            str(pretrained_runs()[-1])]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "robustness on paper_regulation -- 2 seeds 10000-10001" in out and "8 episodes in" in out
    assert "quadrotor" in out and "ppo slave-only (ppo-slave-only-s2)" in out
    data = json.loads(out_json.read_text())
    assert [v["name"] for v in data["variants"]] == ["nominal", "quadrotor"] and data["torch_threads"] == 1
    learned = data["contenders"][1]
    assert learned["partner_baseline"] is True and learned["run"]["learner"] == "slave-only"
    assert set(data["variants"][1]["results"]) == {"admittance", "ppo slave-only (ppo-slave-only-s2)"}
    text = markdown.read_text()
    assert "| `quadrotor` |" in text and text.count("| `") == 2

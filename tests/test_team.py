"""Teams of per-robot learners (cable_comanip_env.learning.team): each robot flown by its own run."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from test_learning import BUDGET, SHORT, SHORT_CONFIG, tiny_hyperparams  # noqa: E402

from cable_comanip_env import CableComanipEnv  # noqa: E402
from cable_comanip_env.core.params import AGENTS, ConfigError  # noqa: E402
from cable_comanip_env.learning.policies import load_run  # noqa: E402
from cable_comanip_env.learning.pretrained import pretrained_teams  # noqa: E402
from cable_comanip_env.learning.team import TEAM_FILE, is_team, load_team, make_team  # noqa: E402
from cable_comanip_env.learning.train import train  # noqa: E402
from cable_comanip_env.tools.cli import main  # noqa: E402
from cable_comanip_env.tools.compare import compare, team_contender  # noqa: E402

# The tests share costly module-scoped fixtures (runs and partnered, tiny training runs): one xdist worker runs
# them all, so they are built once per suite, not once per worker (pyproject's --dist loadgroup).
pytestmark = pytest.mark.xdist_group("test_team")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Tiny master-only, slave-only and residual-slave-only runs (two training seeds of the first two)."""
    root = tmp_path_factory.mktemp("team-runs")
    made = {}
    for kind, seed in (("master-only", 3), ("slave-only", 3), ("master-only", 4), ("slave-only", 4),
                       ("residual-slave-only", 3), ("shared", 3)):
        out = root / f"{kind}-s{seed}"
        train(kind, "ppo", out=out, timesteps=BUDGET, seed=seed, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", kind), progress=False, eval_freq=64, eval_episodes=1, n_envs=1,
              log=lambda line: None)
        made[(kind, seed)] = out
    return made


def _episode(policy_factory, steps=40, seed=10_000):
    env = CableComanipEnv(SHORT_CONFIG)
    observations, _ = env.reset(seed=seed)
    act = policy_factory(env)
    trace = []
    while env.agents and len(trace) < steps:
        actions = act(observations)
        trace.append((observations, actions))
        observations, *_ = env.step(actions)
    env.close()
    return trace


def test_each_robot_acts_as_its_own_run_would(runs, tmp_path):
    """The team's master acts exactly as the master-only run's learned master, its slave as the
    slave-only run's learned slave, on the same observations."""
    team = make_team(runs[("master-only", 3)], runs[("slave-only", 3)], tmp_path / "team")
    master, slave = load_run(runs[("master-only", 3)]), load_run(runs[("slave-only", 3)])
    env = CableComanipEnv(SHORT_CONFIG)
    master_alone, slave_alone = master.policy.for_env(env), slave.policy.for_env(env)
    trace = _episode(team.policy_factory)
    assert len(trace) == 40
    for observations, actions in trace:
        assert set(actions) == set(AGENTS)
        np.testing.assert_array_equal(actions["master"], master_alone(observations)["master"])
        np.testing.assert_array_equal(actions["slave"], slave_alone(observations)["slave"])


def test_a_robot_acts_from_its_own_observation_only(runs, tmp_path):
    """Communication-less: changing the slave's observation never changes the master's action."""
    team = make_team(runs[("master-only", 3)], runs[("slave-only", 3)], tmp_path / "team")
    act = team.policy_factory(CableComanipEnv(SHORT_CONFIG))
    rng = np.random.default_rng(0)
    for observations, actions in _episode(team.policy_factory, steps=5):
        scrambled = {"master": observations["master"],
                     "slave": rng.normal(size=observations["slave"].shape).astype(np.float32)}
        np.testing.assert_array_equal(act(scrambled)["master"], actions["master"])


def test_a_residual_member_keeps_its_training_composition(runs, tmp_path):
    team = make_team(runs[("master-only", 3)], runs[("residual-slave-only", 3)], tmp_path / "team")
    assert team.uses_baseline
    residual = load_run(runs[("residual-slave-only", 3)])
    alone = residual.policy.for_env(CableComanipEnv(SHORT_CONFIG))
    for observations, actions in _episode(team.policy_factory, steps=10):
        np.testing.assert_array_equal(actions["slave"], alone(observations)["slave"])
    assert team_contender(team).flags.baseline_role == "residual"


def test_make_team_copies_best_checkpoints_into_a_self_contained_directory(runs, tmp_path):
    best = runs[("master-only", 3)] / "best"
    assert (best / "policy.pt").is_file() and not (best / "train.yaml").is_file()
    team = make_team(best, runs[("slave-only", 3)], tmp_path / "team")
    settings = yaml.safe_load((tmp_path / "team" / TEAM_FILE).read_text())
    assert settings["format"] == 1 and settings["members"] == {"master": "master", "slave": "slave"}
    assert settings["sources"]["master"]["checkpoint"] == "best"
    assert settings["sources"]["slave"]["checkpoint"] == "final"
    for agent in AGENTS:
        names = {f.name for f in (tmp_path / "team" / agent).iterdir()}
        assert names == {"policy.pt", "normalization.json", "config.yaml", "train.yaml", "metadata.json"}
    assert (tmp_path / "team" / "master" / "policy.pt").read_bytes() == (best / "policy.pt").read_bytes()
    # the copy is self-contained: it still loads after the sources are gone
    moved = tmp_path / "elsewhere"
    shutil.copytree(tmp_path / "team", moved)
    np.testing.assert_array_equal(_episode(load_team(moved).policy_factory, 5)[-1][1]["master"],
                                  _episode(team.policy_factory, 5)[-1][1]["master"])


@pytest.mark.parametrize("master_kind, slave_kind", [("slave-only", "slave-only"), ("master-only", "master-only"),
                                                     ("master-only", "shared")])
def test_make_team_refuses_wrong_members_and_writes_nothing(runs, tmp_path, master_kind, slave_kind):
    with pytest.raises(ValueError, match="must be one of"):
        make_team(runs[(master_kind, 3)], runs[(slave_kind, 3)], tmp_path / "team")
    assert not (tmp_path / "team").exists()


def test_make_team_never_overwrites(runs, tmp_path):
    (tmp_path / "team").mkdir()
    with pytest.raises(FileExistsError):
        make_team(runs[("master-only", 3)], runs[("slave-only", 3)], tmp_path / "team")
    assert list((tmp_path / "team").iterdir()) == []


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.update(members={"master": "../outside", "slave": "slave"}), "leaves the team directory"),
    (lambda s: s.update(members={"master": "/etc", "slave": "slave"}), "leaves the team directory"),
    (lambda s: s.update(members={"master": "master"}), "one run per robot"),
    (lambda s: s.update(format=2), "format"),
    (lambda s: s.update(extra=1), "unknown keys"),
    (lambda s: s.update(members={"master": "slave", "slave": "slave"}), "must be one of"),
])
def test_load_team_refuses_bad_team_files(runs, tmp_path, edit, message):
    make_team(runs[("master-only", 3)], runs[("slave-only", 3)], tmp_path / "team")
    file = tmp_path / "team" / TEAM_FILE
    settings = yaml.safe_load(file.read_text())
    edit(settings)
    file.write_text(yaml.safe_dump(settings))
    with pytest.raises(ConfigError, match=message):
        load_team(tmp_path / "team")


def test_load_team_refuses_hostile_yaml(runs, tmp_path):
    make_team(runs[("master-only", 3)], runs[("slave-only", 3)], tmp_path / "team")
    marker = tmp_path / "ran"
    (tmp_path / "team" / TEAM_FILE).write_text(
        f"!!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ValueError):
        load_team(tmp_path / "team")
    assert not marker.exists()


def test_teams_of_two_seeds_group_into_one_row(runs, tmp_path):
    teams = [load_team(make_team(runs[("master-only", s)], runs[("slave-only", s)], tmp_path / f"t{s}").path)
             for s in (3, 4)]
    contenders = [team_contender(team) for team in teams]
    assert [c.run.training_seed for c in contenders] == [3, 4]
    assert contenders[0].run.group_key == contenders[1].run.group_key
    assert contenders[0].flags.communication_less and not contenders[0].flags.uses_baseline
    comparison = compare(contenders, SHORT_CONFIG, seeds=[10_000, 10_001], progress=False)
    assert len(comparison.groups) == 1 and len(comparison.groups[0].members) == 2
    # a team mixing checkpoints is another learner
    mixed = team_contender(make_team(runs[("master-only", 4)] / "best", runs[("slave-only", 4)], tmp_path / "mixed"))
    assert mixed.run.group_key != contenders[0].run.group_key


def test_cli_team_and_compare(runs, tmp_path, capsys):
    out = tmp_path / "team"
    assert main(["team", "--master", str(runs[("master-only", 3)]), "--slave", str(runs[("slave-only", 3)]),
                 "--out", str(out)]) == 0
    assert is_team(out) and "compare it" in capsys.readouterr().out
    assert main(["compare", str(out), "--episodes", "1", "--set", "task.time_limit=1.0", "--no-progress",
                 "--json", str(tmp_path / "c.json")]) == 0
    data = json.loads((tmp_path / "c.json").read_text())
    entry = [c for c in data["contenders"] if c["label"] == "ppo team (team)"][0]
    assert entry["communication_less"] is True and entry["uses_baseline"] is False
    assert main(["team", "--master", str(runs[("slave-only", 3)]), "--slave", str(runs[("slave-only", 3)]),
                 "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad").exists()


def test_shipped_teams_load_and_are_small():
    for path in pretrained_teams():
        files = [f for f in Path(path).rglob("*") if f.is_file()]
        assert sum(f.stat().st_size for f in files) < 2_000_000
        team = load_team(path)
        for run in team.members.values():
            meta = json.loads((run.path / "metadata.json").read_text())
            assert meta["git_commit"] and not meta["git_commit"].endswith("+dirty")
        assert len(_episode(team.policy_factory, steps=3)) == 3


# ---------------------------------------------------------------------------- train --partner
@pytest.fixture(scope="module")
def partnered(runs, tmp_path_factory):
    """Slave-only runs trained next to the tiny master-only run (seeds 3 and 4), on the batched and the loop vec env."""
    root = tmp_path_factory.mktemp("partnered")
    made = {}
    for seed, vec_env in ((3, "batched"), (4, "batched"), (3, "dummy")):
        out = root / f"slave-s{seed}-{vec_env}"
        train("slave-only", "ppo", out=out, timesteps=BUDGET, seed=seed, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", "slave-only"), progress=False, eval_freq=64, eval_episodes=1,
              n_envs=2, log=lambda line: None, vec_env=vec_env, partner=runs[("master-only", seed)] / "best")
        made[(seed, vec_env)] = out
    return made


def test_a_partnered_run_ships_its_partner_and_flies_with_it(runs, partnered):
    out = partnered[(3, "batched")]
    source = runs[("master-only", 3)] / "best"
    assert (out / "partner" / "policy.pt").read_bytes() == (source / "policy.pt").read_bytes()
    settings = yaml.safe_load((out / "train.yaml").read_text())
    assert settings["partner"]["learner"] == "master-only" and settings["partner"]["checkpoint"] == "best"
    assert settings["partner"]["seed"] == 3
    run, master = load_run(out), load_run(source)
    assert run.policy.partner is not None
    env = CableComanipEnv(SHORT_CONFIG)
    master_alone = master.policy.robot_actor(env, "master")
    slave_alone = run.policy.robot_actor(env, "slave")
    for observations, actions in _episode(run.policy_factory, steps=20):
        np.testing.assert_array_equal(actions["master"], master_alone(observations["master"]))
        np.testing.assert_array_equal(actions["slave"], slave_alone(observations["slave"]))
    # its best/ flies with the same partner
    best = load_run(out / "best")
    assert best.policy.partner is not None
    best_master = best.policy.partner.robot_actor(env, "master")
    for observations, actions in _episode(best.policy_factory, steps=5):
        np.testing.assert_array_equal(actions["master"], best_master(observations["master"]))
        np.testing.assert_array_equal(actions["master"], master_alone(observations["master"]))


def test_the_training_view_flies_the_partner(runs):
    """In training the other robot acts with the partner's policy from its own observation."""
    from cable_comanip_env.learning.learner_envs import make_learner_env

    partner = load_run(runs[("master-only", 3)]).policy
    view = make_learner_env("slave-only", SHORT_CONFIG, partner=partner)
    reference = CableComanipEnv(SHORT_CONFIG)
    observation, _ = view.reset(seed=7)
    observations, _ = reference.reset(seed=7)
    act = partner.robot_actor(reference, "master")
    rng = np.random.default_rng(1)
    for _ in range(15):
        slave_action = rng.uniform(-0.2, 0.2, 3).astype(np.float32)
        observation, *_ = view.step(slave_action)
        observations, *_ = reference.step({"master": act(observations["master"]), "slave": slave_action})
        np.testing.assert_array_equal(observation, observations["slave"])


def test_the_batched_partner_acts_as_the_single_one_row_by_row(runs):
    from cable_comanip_env.envs.batched import BatchedCableEnv

    partner = load_run(runs[("master-only", 3)]).policy
    batched = BatchedCableEnv(4, SHORT_CONFIG)
    observations, _ = batched.reset(seed=0)
    batch_act = partner.robot_actor_batch(batched, "master")
    single_act = partner.robot_actor(CableComanipEnv(SHORT_CONFIG), "master")
    actions = batch_act(observations["master"])
    assert actions.shape == (4, 3)
    for i in range(4):  # one network call on 4 rows against 4 calls on one: float32 rounding at most
        np.testing.assert_allclose(actions[i], single_act(observations["master"][i]), rtol=0, atol=1e-6)


def test_partnered_runs_are_communication_less_without_the_baseline_and_group(partnered):
    from cable_comanip_env.tools.compare import learned_contender

    contenders = [learned_contender(load_run(partnered[(seed, "batched")])) for seed in (3, 4)]
    for contender in contenders:
        assert contender.flags.communication_less and not contender.flags.uses_baseline
        assert contender.flags.baseline_role == "none"
    assert contenders[0].run.group_key == contenders[1].run.group_key
    # the batched and the loop vec env train the same learner (the vec env is not in train.yaml) ...
    assert learned_contender(load_run(partnered[(3, "dummy")])).run.group_key == contenders[0].run.group_key


def test_a_run_next_to_the_baseline_is_another_learner(runs, partnered):
    from cable_comanip_env.tools.compare import learned_contender

    plain = learned_contender(load_run(runs[("slave-only", 3)]))
    assert plain.flags.baseline_role == "partner"
    assert plain.run.group_key != learned_contender(load_run(partnered[(3, "batched")])).run.group_key


@pytest.mark.parametrize("kind, partner_kind, message", [
    ("slave-only", ("slave-only", 3), "must be a master-only"),
    ("slave-only", ("shared", 3), "must be a master-only"),
    ("shared", ("master-only", 3), "no partner"),
    ("master-only", ("master-only", 4), "must be a slave-only"),
])
def test_train_refuses_bad_partners_before_writing(runs, tmp_path, kind, partner_kind, message):
    with pytest.raises(ConfigError, match=message):
        train(kind, "ppo", out=tmp_path / "run", timesteps=BUDGET, seed=3, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", kind), progress=False, n_envs=1, log=lambda line: None,
              partner=runs[partner_kind])
    assert not (tmp_path / "run").exists()


def test_train_refuses_a_partner_with_its_own_partner(partnered, tmp_path):
    with pytest.raises(ConfigError, match="itself trained with a learned partner"):
        train("master-only", "ppo", out=tmp_path / "run", timesteps=BUDGET, seed=3, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", "master-only"), progress=False, n_envs=1, log=lambda line: None,
              partner=partnered[(3, "batched")])
    assert not (tmp_path / "run").exists()


def test_train_refuses_a_missing_partner(tmp_path):
    with pytest.raises(FileNotFoundError):
        train("slave-only", "ppo", out=tmp_path / "run", timesteps=BUDGET, seed=3, overrides=SHORT,
              hyperparams=tiny_hyperparams("ppo", "slave-only"), progress=False, n_envs=1, log=lambda line: None,
              partner=tmp_path / "nowhere")
    assert not (tmp_path / "run").exists()


def test_a_team_of_a_partnered_slave_is_self_contained(runs, partnered, tmp_path):
    """The slave member keeps the partner it was trained with (copied along), and the team flies
    each robot with its own member: here the very master the slave was trained next to."""
    team = make_team(runs[("master-only", 3)] / "best", partnered[(3, "batched")] / "best", tmp_path / "team")
    assert (tmp_path / "team" / "slave" / "partner" / "policy.pt").is_file()
    run = load_run(partnered[(3, "batched")] / "best")
    for observations, actions in _episode(team.policy_factory, steps=10):
        expected = run.policy.for_env(CableComanipEnv(SHORT_CONFIG))(observations)
        for agent in AGENTS:
            np.testing.assert_array_equal(actions[agent], expected[agent])


def test_the_best_policies_of_two_runs_get_two_labels(runs):
    labels = {load_run(runs[("master-only", seed)] / "best").label for seed in (3, 4)}
    assert labels == {"ppo master-only (master-only-s3/best)", "ppo master-only (master-only-s4/best)"}


def test_a_partner_with_an_observation_history_is_refused(runs):
    from cable_comanip_env.learning.policies import LearnedPolicy, check_partner

    master = load_run(runs[("master-only", 3)]).policy
    stacked = LearnedPolicy(master.model, "master-only", master.normalizer, frame_stack=2)
    with pytest.raises(ValueError, match="observation history"):
        check_partner("slave-only", stacked)
    check_partner("slave-only", master)  # the same model without a history is a partner

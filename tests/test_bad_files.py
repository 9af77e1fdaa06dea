"""Issue 25: every bad file the package reads is a one-line error naming the file and the field.

A refused load changes nothing and runs nothing (no pickle, no eval); on the command line it is
exit code 2 and one line on stderr, no traceback. Also the output folders (a real write check,
before any work) and the videos' folder policy, atomic files, frame rate and size.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from cable_comanip_env.core.config import load_config, read_yaml
from cable_comanip_env.core.params import ConfigError
from cable_comanip_env.tools.cli import main

pytest.importorskip("stable_baselines3")

from cable_comanip_env.learning.hyperparams import entry_from_dict, load_hyperparams  # noqa: E402
from cable_comanip_env.learning.normalization import NormalizationStats  # noqa: E402
from cable_comanip_env.learning.policies import load_run  # noqa: E402
from cable_comanip_env.learning.pretrained import pretrained_directory  # noqa: E402
from cable_comanip_env.learning.run_format import copy_run  # noqa: E402
from cable_comanip_env.learning.team import load_team  # noqa: E402

SHIPPED = "ppo-slave-only-s0"


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    """A copy of a shipped data-only run, to spoil."""
    target = tmp_path / "run"
    shutil.copytree(pretrained_directory() / SHIPPED, target)
    return target


def _one_line_exit_2(argv, capsys) -> str:
    """Run the CLI; it must exit 2 with exactly one line on stderr (no traceback). Returns the line."""
    try:
        code = main(argv)
    except SystemExit as stop:  # argparse's own refusals (an option's type)
        code = stop.code
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _files(directory: Path) -> dict:
    """Every file below `directory` with its bytes (to show that a refused load changed nothing)."""
    return {p.relative_to(directory): p.read_bytes() for p in sorted(directory.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def _compare_argv(run: Path) -> list:
    return ["compare", str(run), "--no-baseline", "--episodes", "1", "--no-progress"]


# ---------------------------------------------------------------------------- 1. policy.pt
def test_a_text_file_as_policy_pt_is_one_line_naming_the_file(run_dir, capsys):
    (run_dir / "policy.pt").write_text("these are not weights\n")
    before = _files(run_dir)
    with pytest.raises(ValueError, match=r"policy\.pt: not a torch weights file"):
        load_run(run_dir)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "policy.pt" in line and "not a torch weights file" in line
    assert _files(run_dir) == before


def test_a_policy_pt_symlink_out_of_the_run_is_refused_before_it_is_read(run_dir, capsys):
    (run_dir / "policy.pt").unlink()
    (run_dir / "policy.pt").symlink_to("/etc/passwd")
    with pytest.raises(ConfigError, match=r"policy\.pt.* leaves the run directory"):
        load_run(run_dir)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "policy.pt" in line and "leaves the run directory" in line


def test_a_run_file_that_is_not_a_regular_file_is_refused(run_dir):
    (run_dir / "train.yaml").unlink()
    os.mkfifo(run_dir / "train.yaml")  # reading it would block forever
    with pytest.raises(ConfigError, match=r"train\.yaml.* not a regular file"):
        load_run(run_dir)


def test_a_symlink_that_stays_inside_the_run_still_loads(run_dir):
    (run_dir / "weights").mkdir()
    (run_dir / "policy.pt").rename(run_dir / "weights" / "final.pt")
    (run_dir / "policy.pt").symlink_to(Path("weights") / "final.pt")
    assert load_run(run_dir).env_kind == "slave-only"


# ---------------------------------------------------------------------------- 2. train.yaml's network
def _spoil_train_yaml(run_dir: Path, **policy_fields) -> None:
    settings = yaml.safe_load((run_dir / "train.yaml").read_text())
    hyperparams = settings["hyperparams"]
    for key, value in policy_fields.items():
        if key == "policy":
            hyperparams["policy"] = value
        else:
            hyperparams["policy_kwargs"][key] = value
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings, sort_keys=False))


@pytest.mark.parametrize("fields, message", [
    ({"net_arch": [-64, 64]}, r"policy_kwargs\.net_arch\[0\]=-64 must be a whole number in 1\.\.4,096"),
    ({"net_arch": ["abc"]}, r"policy_kwargs\.net_arch\[0\]='abc' is not a number"),
    ({"net_arch": [64.5]}, r"policy_kwargs\.net_arch\[0\]=64\.5 must be a whole number"),
    ({"net_arch": [True]}, r"policy_kwargs\.net_arch\[0\]=True is not a number"),
    ({"net_arch": "64"}, r"policy_kwargs\.net_arch must be a list of layer widths"),
    ({"net_arch": [64] * 17}, r"policy_kwargs\.net_arch has 17 layers \(at most 16\)"),
    ({"net_arch": {"pi": [64], "qf": [64]}}, r"policy_kwargs\.net_arch: unknown key 'qf'"),
    ({"net_arch": [100000, 100000]}, r"policy_kwargs\.net_arch\[0\]=100000 must be a whole number in 1\.\.4,096"),
    ({"policy": "CnnPolicy"}, r"policy='CnnPolicy': expected 'MlpPolicy'"),
    ({"features_extractor_class": "os.system"}, r"unknown policy_kwargs key 'features_extractor_class'"),
    ({"log_std_init": "high"}, r"policy_kwargs\.log_std_init='high' is not a number"),
    ({"ortho_init": "yes"}, r"policy_kwargs\.ortho_init='yes' must be true or false"),
])
def test_a_bad_network_in_train_yaml_is_one_line_naming_the_file_and_field(run_dir, capsys, fields, message):
    _spoil_train_yaml(run_dir, **fields)
    with pytest.raises(ConfigError, match=r"train\.yaml: hyperparams: " + message):
        load_run(run_dir)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "train.yaml" in line


def test_hyperparameter_files_refuse_the_same_networks():
    with pytest.raises(ConfigError, match=r"net_arch\[1\]=100000"):
        entry_from_dict("sac", "slave-only", {"policy_kwargs": {"net_arch": [64, 100000]}})
    with pytest.raises(ConfigError, match=r"net_arch\.vf\[0\]=0 must be"):
        entry_from_dict("ppo", "shared", {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [0]}}})
    with pytest.raises(ConfigError, match=r"unknown policy_kwargs key 'ortho_init'"):  # a PPO key, not SAC's
        entry_from_dict("sac", "slave-only", {"policy_kwargs": {"ortho_init": False}})
    ok = entry_from_dict("ppo", "slave-only", {"policy_kwargs": {"net_arch": {"pi": [32], "vf": [64, 64]},
                                                                 "ortho_init": False}})
    assert ok.policy_kwargs["net_arch"] == {"pi": [32], "vf": [64, 64]}


def test_a_network_over_the_parameter_bound_is_refused_before_anything_is_built():
    from gymnasium import spaces

    from cable_comanip_env.learning.run_format import MAX_POLICY_PARAMETERS, build_policy, policy_parameters

    class Unbuildable:
        def __init__(self, *args, **kwargs):
            raise AssertionError("the policy was constructed: the bound must be checked before")

    wide = entry_from_dict("ppo", "slave-only", {"policy_kwargs": {"net_arch": [4096] * 4}})
    box = spaces.Box(-1.0, 1.0, (30,), np.float32)
    action = spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert policy_parameters(wide, box, action) > MAX_POLICY_PARAMETERS
    with pytest.raises(ConfigError, match=r"net_arch .* parameters \(at most 10,000,000\)"):
        build_policy(wide, box, action, (Unbuildable, wide.sb3_policy_kwargs()))
    small = entry_from_dict("ppo", "slave-only", {"policy_kwargs": {"net_arch": [64, 64]}})
    policy = build_policy(small, box, action)
    assert sum(p.numel() for p in policy.parameters()) <= policy_parameters(small, box, action)


# ---------------------------------------------------------------------------- 3. JSON nested too deep
def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


def test_metadata_json_nested_100000_deep_is_one_line(run_dir, capsys, tmp_path):
    (run_dir / "metadata.json").write_text('{"run_format": 1, "x": ' + _deep(100_000) + "}")
    with pytest.raises(ConfigError, match=r"metadata\.json'?: JSON nested more than 64 levels deep"):
        load_run(run_dir)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "metadata.json" in line and "nested" in line
    with pytest.raises(ConfigError, match=r"metadata\.json'?: JSON nested"):
        copy_run(run_dir, tmp_path / "copy")
    assert not (tmp_path / "copy").exists()


def test_normalization_json_nested_100000_deep_is_one_line(run_dir, capsys):
    (run_dir / "normalization.json").write_text('{"format": 1, "obs_rms": ' + _deep(100_000) + "}")
    with pytest.raises(ValueError, match=r"normalization\.json'?: JSON nested more than 64 levels deep"):
        NormalizationStats.load(run_dir / "normalization.json")
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "normalization.json" in line and "nested" in line


def test_json_files_that_are_not_json_or_too_big_are_one_line(tmp_path):
    from cable_comanip_env.core.config import MAX_JSON_BYTES, read_json

    cases = {"binary.json": b"\xff\xfe\x00garbage", "text.json": b"not json", "dup.json": b'{"a": 1, "a": 2}',
             "big.json": b"[" + b"0," * (MAX_JSON_BYTES // 2) + b"0]", "digits.json": b"1" * 5000}
    messages = {"binary.json": "not UTF-8", "text.json": "not valid JSON", "dup.json": "duplicate key 'a'",
                "big.json": "larger than", "digits.json": "not valid JSON"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ConfigError, match=messages[name]) as error:
            read_json(tmp_path / name)
        assert name in str(error.value) and "\n" not in str(error.value)


# ---------------------------------------------------------------------------- 4. partner/ loops
def test_a_partner_symlink_to_the_run_itself_is_refused(run_dir, capsys):
    settings = yaml.safe_load((run_dir / "train.yaml").read_text())
    settings["partner"] = {"learner": "master-only", "checkpoint": "final"}
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings, sort_keys=False))
    (run_dir / "partner").symlink_to(".")
    with pytest.raises(ConfigError, match=r"partner.* leaves the run directory"):
        load_run(run_dir)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "partner" in line


def test_a_partner_that_has_a_partner_itself_is_refused_before_it_is_loaded(run_dir):
    settings = yaml.safe_load((run_dir / "train.yaml").read_text())
    settings["partner"] = {"learner": "slave-only"}
    (run_dir / "train.yaml").write_text(yaml.safe_dump(settings, sort_keys=False))
    shutil.copytree(run_dir, run_dir.parent / "partner-copy")
    (run_dir.parent / "partner-copy").rename(run_dir / "partner")  # its train.yaml names a partner too
    with pytest.raises(ConfigError, match=r"partner.*has a partner itself"):
        load_run(run_dir)


# ---------------------------------------------------------------------------- 5. numbers in normalization.json
def _spoil_normalization(run_dir: Path, path: tuple, raw: str) -> Path:
    """Set the field at `path` to the JSON text `raw` (written verbatim, e.g. a 400-digit integer)."""
    data = json.loads((run_dir / "normalization.json").read_text())
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = "__RAW__"
    file = run_dir / "normalization.json"
    file.write_text(json.dumps(data).replace('"__RAW__"', raw))
    return file


@pytest.mark.parametrize("path, raw, message", [
    (("clip_obs",), "1" + "0" * 400, r"clip_obs must be a finite number, got <int of 1329 bits> \(too large\)"),
    (("clip_obs",), "1e400", r"clip_obs must be a finite number, got inf"),
    (("clip_obs",), '"10"', r"clip_obs must be a finite number, got '10' \(a string\)"),
    (("clip_obs",), "true", r"clip_obs must be a finite number, got True \(a bool\)"),
    (("epsilon",), "false", r"epsilon must be a finite number, got False \(a bool\)"),
    (("gamma",), "NaN", r"gamma must be a finite number, got nan"),
    (("obs_rms", "count"), "true", r"obs_rms\.count must be a finite number, got True \(a bool\)"),
    (("obs_rms", "mean"), '["0.5"]', r"obs_rms\.mean\[0\] must be a finite number, got '0\.5' \(a string\)"),
    (("obs_rms", "var"), "[true]", r"obs_rms\.var\[0\] must be a finite number, got True \(a bool\)"),
    (("obs_rms", "mean"), "[" + "9" * 400 + "]",
     r"obs_rms\.mean\[0\] must be a finite number, got <int of 1329 bits> \(too large\)"),
    (("ret_rms", "mean"), "true", r"ret_rms\.mean must be a finite number, got True \(a bool\)"),
    (("format",), "true", r"format=True; this version reads formats 1, 2, 3 and 4"),
    (("norm_obs",), "1", r"norm_obs must be true or false"),
])
def test_bad_numbers_in_normalization_json_are_refused_naming_the_field(run_dir, capsys, path, raw, message):
    file = _spoil_normalization(run_dir, path, raw)
    with pytest.raises(ValueError, match=r"normalization\.json: " + message):
        NormalizationStats.load(file)
    line = _one_line_exit_2(_compare_argv(run_dir), capsys)
    assert "normalization.json" in line


# ---------------------------------------------------------------------------- 6. duplicate YAML keys
def test_a_scenario_with_a_duplicated_key_names_the_key_and_the_file(tmp_path, capsys):
    scenario = tmp_path / "dup.yaml"
    scenario.write_text("load:\n  mass: 0.9\n  mass: 50.0\n")
    with pytest.raises(ConfigError, match=r"dup\.yaml'?: duplicate key 'mass' \(line 3, column 3\)"):
        load_config(scenario)
    line = _one_line_exit_2(["evaluate", "--scenario", str(scenario), "--seeds", "1", "--no-progress"], capsys)
    assert "duplicate key 'mass'" in line and "dup.yaml" in line


def test_every_yaml_the_package_reads_refuses_duplicate_keys(tmp_path, run_dir):
    hyperparams = tmp_path / "hp.yaml"
    hyperparams.write_text("slave-only:\n  n_envs: 2\n  n_envs: 64\n")
    with pytest.raises(ConfigError, match=r"hp\.yaml'?: duplicate key 'n_envs'"):
        load_hyperparams("ppo", "slave-only", hyperparams)
    (run_dir / "train.yaml").write_text((run_dir / "train.yaml").read_text() + "seed: 7\n")
    with pytest.raises(ConfigError, match=r"train\.yaml'?: duplicate key 'seed'"):
        load_run(run_dir)
    team = tmp_path / "team"
    shutil.copytree(pretrained_directory() / "ppo-team-s0", team)
    (team / "team.yaml").write_text((team / "team.yaml").read_text() + "format: 1\n")
    with pytest.raises(ConfigError, match=r"team\.yaml'?: duplicate key 'format'"):
        load_team(team)
    from cable_comanip_env.tools.cli import parse_set

    with pytest.raises(ConfigError, match=r"--set 'load': duplicate key 'mass'"):
        parse_set(["load={mass: 0.9, mass: 50.0}"])


def test_merge_keys_may_still_override_what_they_merge(tmp_path):
    """The hyperparameter files' ``<<: *default`` followed by an override is not a duplicate."""
    file = tmp_path / "hp.yaml"
    file.write_text("default: &default\n  n_envs: 2\n  n_steps: 32\nslave-only:\n  <<: *default\n  n_envs: 4\n")
    assert read_yaml(file)["slave-only"] == {"n_envs": 4, "n_steps": 32}
    assert load_hyperparams("ppo", "slave-only", file).n_envs == 4


# ---------------------------------------------------------------------------- 7. a scenario that is a directory
def test_a_scenario_path_that_is_a_directory_says_so(tmp_path, capsys):
    (tmp_path / "scenarios.yaml").mkdir()
    with pytest.raises(ConfigError, match=r"scenarios\.yaml' is a directory, not a YAML file"):
        load_config(tmp_path / "scenarios.yaml")
    with pytest.raises(ConfigError, match=r"is a directory, not a YAML file"):
        load_config(str(tmp_path) + "/")
    line = _one_line_exit_2(["evaluate", "--scenario", str(tmp_path), "--seeds", "1", "--no-progress"], capsys)
    assert "is a directory" in line


# ---------------------------------------------------------------------------- 8. output folders really written
def _unwritable_folder() -> Path:
    """A folder that os.access calls writable for root but where no file can be created."""
    folder = Path("/proc")
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        pytest.skip("needs /proc and root (os.access then says yes although nothing can be created)")
    return folder


def test_output_files_are_checked_by_writing_not_by_os_access(tmp_path):
    from cable_comanip_env.tools.outputs import check_output_dir, check_output_file

    folder = _unwritable_folder()
    with pytest.raises(ValueError, match=r"--markdown .*x\.md': cannot create a file in the folder '/proc', it is not "
                                         r"writable"):
        check_output_file(folder / "x.md", "--markdown")
    with pytest.raises(ValueError, match=r"--out .*: cannot create a file in the folder '/proc'"):
        check_output_dir(folder / "a" / "b", "--out")
    check_output_file(tmp_path / "ok.json", "--json")  # a writable folder passes and is left as it was
    check_output_dir(tmp_path / "new" / "run", "--out")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv", [
    ["compare", "--markdown=/proc/x.md", "--episodes", "1", "--no-progress"],
    ["compare", "--json", "/proc/x.json", "--episodes", "1", "--no-progress"],
    ["evaluate", "--json", "/proc/x.json", "--seeds", "1", "--no-progress"],
    ["reproduce", "thrust_cost", "--quick", "--json", "/proc/x.json", "--no-progress"],
    ["bench", "--steps", "10", "--repeats", "1", "--no-batched", "--json", "/proc/x.json"],
    ["team", "--master", "m", "--slave", "s", "--out", "/proc/team"],
])
def test_every_command_checks_its_outputs_before_any_work(argv, capsys, monkeypatch):
    _unwritable_folder()
    import cable_comanip_env.tools.cli as cli

    def no_work(*args, **kwargs):
        raise AssertionError("work started before the output was checked")

    for name in ("compare", "evaluate_cases", "run_experiment", "run_bench", "load_run"):
        monkeypatch.setattr(cli, name, no_work, raising=False)
    import cable_comanip_env.learning.team as team

    monkeypatch.setattr(team, "make_team", no_work)
    line = _one_line_exit_2(argv, capsys)
    assert "/proc" in line and "cannot create a file" in line


# ---------------------------------------------------------------------------- 9. videos
def _needs_video():
    pytest.importorskip("imageio")
    pytest.importorskip("imageio_ffmpeg")


def _needs_gl():
    from cable_comanip_env.envs.rendering import EnvRenderer

    import cable_comanip_env

    probe = cable_comanip_env.parallel_env()
    probe.reset(seed=0)
    try:
        EnvRenderer(probe.physics, "rgb_array", width=32, height=32, task=probe.task).close()
    except Exception as error:  # no offscreen GL here
        pytest.skip(f"no offscreen GL: {error}")
    finally:
        probe.close()


def test_one_folder_policy_for_every_video_command(tmp_path, capsys):
    """Every command creates the video folder when its parent exists and refuses otherwise."""
    missing_parent = tmp_path / "typo" / "videos"
    for argv in (["evaluate", "--seeds", "1", "--set", "task.time_limit=0.1", "--no-progress"],
                 ["reproduce", "thrust_cost", "--quick", "--no-progress"]):
        line = _one_line_exit_2(argv + ["--video", str(missing_parent)], capsys)
        assert "--video" in line and "does not exist" in line and "typo" in line
        assert not (tmp_path / "typo").exists()
    from cable_comanip_env.tools.evaluate import evaluate_cases
    from cable_comanip_env.tools.reproduce import run_experiment

    with pytest.raises(ValueError, match=r"video_dir .*typo.*does not exist"):
        evaluate_cases("paper_regulation", [1.5], [0], progress=False, video_dir=missing_parent)
    with pytest.raises(ValueError, match=r"video_dir .*typo.*does not exist"):
        run_experiment("thrust_cost", quick=True, video_dir=missing_parent)
    assert not (tmp_path / "typo").exists()


def test_reproduce_creates_a_new_video_folder_whose_parent_exists(tmp_path, capsys, monkeypatch):
    import cable_comanip_env.tools.cli as cli

    seen = {}

    def fake_run(name, **kwargs):
        seen.update(kwargs)
        raise ValueError("stop here")

    monkeypatch.setattr(cli, "run_experiment", fake_run)
    _needs_video()
    line = _one_line_exit_2(["reproduce", "thrust_cost", "--quick", "--video", str(tmp_path / "new"),
                             "--video-fps", "10", "--video-width", "320", "--video-height", "240"], capsys)
    assert "stop here" in line
    assert (tmp_path / "new").is_dir()
    assert (seen["video_fps"], seen["video_width"], seen["video_height"]) == (10.0, 320, 240)


@pytest.mark.parametrize("options, message", [
    (["--video-fps", "0"], "--video-fps 0"),
    (["--video-fps", "-5"], "--video-fps -5"),
    (["--video-fps", "nan"], "--video-fps: 'nan' is not a finite number"),
    (["--video-fps", "abc"], "--video-fps"),
    (["--video-fps", "5000"], "--video-fps 5000"),
    (["--video-width", "15"], "--video-width 15"),
    (["--video-width", "1921"], "--video-width 1921"),
    (["--video-width", "321"], "--video-width 321 must be even"),
    (["--video-height", "1082"], "--video-height 1082"),
    (["--video-height", "x"], "--video-height"),
])
def test_bad_video_options_are_one_line(tmp_path, capsys, options, message):
    for command in (["evaluate", "--seeds", "1"], ["reproduce", "thrust_cost", "--quick"]):
        line = _one_line_exit_2(command + ["--no-progress", "--video", str(tmp_path / "v")] + options, capsys)
        assert message in line and "unrecognized" not in line
    assert not (tmp_path / "v").exists()


def test_video_options_without_video_are_refused(capsys):
    line = _one_line_exit_2(["evaluate", "--seeds", "1", "--no-progress", "--video-fps", "10"], capsys)
    assert "--video-fps needs --video" in line


def test_a_video_is_written_under_a_temporary_name_and_renamed_when_complete(tmp_path):
    _needs_video()
    from cable_comanip_env.tools.video import VideoWriter, read_video_frames

    final = tmp_path / "clip.mp4"
    frames = [np.full((32, 48, 3), 30 * k, np.uint8) for k in range(4)]
    writer = VideoWriter(final, 10)
    for frame in frames:
        writer.append(frame)
    assert not final.exists()  # a run killed now leaves no truncated file under the final name
    partial = [p for p in tmp_path.iterdir()]
    assert len(partial) == 1 and partial[0].name.startswith(".clip.") and partial[0].suffix == ".mp4"
    assert writer.close() == 4
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    assert len(read_video_frames(final)) == 4
    mask = os.umask(0o022)
    os.umask(mask)
    assert final.stat().st_mode & 0o777 == 0o666 & ~mask  # as an ordinary file, not the temporary file's 0600


def test_a_video_that_fails_midway_leaves_nothing(tmp_path):
    _needs_video()
    from cable_comanip_env.tools.video import VideoWriter

    final = tmp_path / "clip.mp4"
    final.write_bytes(b"an older complete video")
    with pytest.raises(RuntimeError, match="episode blew up"):
        with VideoWriter(final, 10) as writer:
            writer.append(np.zeros((32, 48, 3), np.uint8))
            raise RuntimeError("episode blew up")
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]
    assert final.read_bytes() == b"an older complete video"  # the old file is not replaced by a broken one


def test_an_unfinished_episode_is_discarded_on_close(tmp_path):
    _needs_video()
    _needs_gl()
    import cable_comanip_env
    from cable_comanip_env.analysis.rollout import admittance_policy_factory
    from cable_comanip_env.tools.video import EpisodeVideos

    env = cable_comanip_env.parallel_env(task__time_limit=0.1)
    videos = EpisodeVideos(env, tmp_path, "x", ["seed0"], width=64, height=48)
    policy = videos.policy_factory(admittance_policy_factory)(env)
    observations, _ = env.reset(seed=0)
    policy(observations)  # one frame, then the run is interrupted
    videos.close()
    env.close()
    assert list(tmp_path.iterdir()) == []


def test_video_fps_decimates_frames_and_size_is_honoured(tmp_path, capsys):
    _needs_video()
    _needs_gl()
    from cable_comanip_env.tools.video import read_video_frames, require_video

    out = tmp_path / "videos"
    code = main(["evaluate", "--internal-forces", "1.5", "--seeds", "1", "--no-near-start",
                 "--set", "task.time_limit=0.2", "--no-progress", "--video", str(out),
                 "--video-fps", "25", "--video-width", "320", "--video-height", "240"])
    assert code == 0, capsys.readouterr().err
    assert "every 2nd step" in capsys.readouterr().out
    frames = read_video_frames(out / "tL+1.5_seed0.mp4")
    assert len(frames) == 6  # 10 steps at 50 Hz, every 2nd state: steps 0, 2, ..., 10
    assert frames[0].shape == (240, 320, 3)
    reader = require_video().get_reader(str(out / "tL+1.5_seed0.mp4"))
    try:
        assert reader.get_meta_data()["fps"] == pytest.approx(25.0)
    finally:
        reader.close()


def test_frame_steps_keep_the_final_state():
    from cable_comanip_env.tools.video import frame_step

    assert frame_step(50.0, None) == 1 and frame_step(50.0, 50) == 1 and frame_step(50.0, 100) == 1
    assert frame_step(50.0, 25) == 2 and frame_step(50.0, 20) == 2 and frame_step(50.0, 10) == 5
    assert frame_step(50.0, 0.5) == 100

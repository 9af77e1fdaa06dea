"""Rendering: readable frames, the target ghost, tension colours, cameras, human mode, videos.

Frames need offscreen GL: ``MUJOCO_GL=egl`` is set before mujoco is imported (here and in
conftest.py); where no GL context can be made, the frame tests skip with the reason. The human
mode's logic runs with a stand-in viewer (there is no display here); its error path is tested
for real.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import math  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import cable_comanip_env  # noqa: E402
from cable_comanip_env.envs import rendering  # noqa: E402
from cable_comanip_env.envs.rendering import (BREAKING_RGBA, CAMERAS, HINT_INSET, HINT_RGB,  # noqa: E402
                                              SLACK_RGBA, TAUT_RGBA, EnvRenderer, display_problem, draw_hint,
                                              edge_hint, frame_colours, project, tension_rgba, tracking_view,
                                              validate_render_options)
from cable_comanip_env.sim.scene import MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH  # noqa: E402
from gl import needs_gl  # noqa: E402  (tests/gl.py: the frame tests' skip condition)

BEAM_RGBA = (0.8, 0.7, 0.3)


def _env(**overrides):
    env = cable_comanip_env.parallel_env(**overrides)
    env.reset(seed=0)
    return env


def _at(env, load_position, load_rpy=(0.0, 0.0, 0.0)):
    env.reset(seed=0, options={"initial_state": {"load_position": list(load_position), "load_rpy": list(load_rpy)}})
    return env


def _dominant_fraction(frame: np.ndarray) -> float:
    """Fraction of pixels taken by the most common colour (quantised to 16 levels a channel)."""
    quantised = (frame // 16).reshape(-1, 3).astype(np.int64)
    keys = quantised[:, 0] * 256 + quantised[:, 1] * 16 + quantised[:, 2]
    return float(np.bincount(keys).max() / keys.size)


def _geom_pixels(renderer: EnvRenderer, *geoms: str) -> tuple:
    """How many pixels of the renderer's frame show each of `geoms`, in their order (one segmentation
    rendering for all of them: a software-GL context and frame cost ~0.3 s)."""
    renderer.update()
    gl = mujoco.Renderer(renderer.model, renderer.height, renderer.width)
    try:
        gl.enable_segmentation_rendering()
        camera = renderer._camera()
        gl.update_scene(renderer.data, camera=camera)
        ids = gl.render()
    finally:
        gl.close()
    is_geom = ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    return tuple(int(np.sum((ids[..., 0] == mujoco.mj_name2id(renderer.model, mujoco.mjtObj.mjOBJ_GEOM, geom))
                            & is_geom)) for geom in geoms)


# ---------------------------------------------------------------------------- what a frame shows
@needs_gl
@pytest.mark.parametrize("camera", CAMERAS)
def test_frame_at_the_target_is_readable_and_shows_the_beam(camera):
    env = _env()
    renderer = EnvRenderer(env.physics, "rgb_array", camera=camera, task=env.task)
    try:
        frame = renderer.render()
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        assert _dominant_fraction(frame) < 0.6
        beam, master, slave = _geom_pixels(renderer, "beam", "master_body", "slave_body")
        assert beam > 100
        assert frame_colours(frame, BEAM_RGBA) > 1e-4  # the beam's gold is in the picture
        if camera != "overview":  # the robots too (the fixed overview is far away)
            assert master > 20 and slave > 20
    finally:
        renderer.close()
        env.close()


@needs_gl
@pytest.mark.parametrize("camera", ["track", "side", "top"])
def test_far_out_in_the_workspace_the_system_stays_in_frame(camera):
    env = _at(_env(), (3.0, 3.0, 2.0))
    np.testing.assert_allclose(env.physics.load_position(), [3.0, 3.0, 2.0])
    renderer = EnvRenderer(env.physics, "rgb_array", camera=camera, task=env.task)
    try:
        frame = renderer.render()
        assert _dominant_fraction(frame) < 0.6
        assert frame_colours(frame, BEAM_RGBA) > 1e-4
        geoms = ("beam", "master_body", "slave_body")
        for geom, pixels in zip(geoms, _geom_pixels(renderer, *geoms)):
            assert pixels > 20, geom
    finally:
        renderer.close()
        env.close()


@needs_gl
def test_the_old_fixed_view_loses_the_far_load_the_tracking_view_does_not():
    env = _at(_env(), (3.0, 3.0, 2.0))
    fixed = EnvRenderer(env.physics, "rgb_array", camera="overview", task=env.task)
    tracking = EnvRenderer(env.physics, "rgb_array", task=env.task)
    try:
        (tracked,), (fixed_view,) = _geom_pixels(tracking, "beam"), _geom_pixels(fixed, "beam")
        assert tracked > 5 * max(fixed_view, 1)
    finally:
        fixed.close()
        tracking.close()
        env.close()


@needs_gl
def test_frame_size_and_force_arrows():
    env = _env()
    renderer = EnvRenderer(env.physics, "rgb_array", width=320, height=240, task=env.task, show_forces=True)
    plain = EnvRenderer(env.physics, "rgb_array", width=320, height=240, task=env.task)
    try:
        with_arrows, without = renderer.render(), plain.render()
        assert with_arrows.shape == (240, 320, 3)
        assert np.any(with_arrows != without)  # the arrows are drawn (both cables are taut at the start)
        assert min(renderer.tensions()) > 0.0
    finally:
        renderer.close()
        plain.close()
        env.close()


@needs_gl
def test_shadows_can_be_switched_off_per_renderer():
    env = _env()
    shaded = EnvRenderer(env.physics, "rgb_array", width=320, height=240, camera="top", task=env.task)
    flat = EnvRenderer(env.physics, "rgb_array", width=320, height=240, camera="top", task=env.task, shadows=False)
    try:
        with_shadows, without = shaded.render(), flat.render()
        assert np.any(with_shadows != without)
        assert np.array_equal(shaded.render(), with_shadows)  # the other renderer left the model's lights alone
        assert env.physics.model.light_castshadow.any()
    finally:
        shaded.close()
        flat.close()
        env.close()


@needs_gl
def test_env_render_returns_the_same_frame_twice_and_leaves_the_physics_alone():
    env = cable_comanip_env.parallel_env(render_mode="rgb_array")
    env.reset(seed=3)
    qpos, qvel, time = env.data.qpos.copy(), env.data.qvel.copy(), env.data.time
    first = env.render()
    second = env.render()
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(env.data.qpos, qpos)
    np.testing.assert_array_equal(env.data.qvel, qvel)
    assert env.data.time == time
    env.close()


# ---------------------------------------------------------------------------- ghost, markers, colours
def test_the_ghost_and_markers_follow_the_configured_target():
    poses = []
    for position, rpy in (((0.3, 0.3, 0.2), (0.0, math.pi / 8, math.pi / 7)), ((-1.0, 2.0, 1.5), (0.0, 0.0, 0.5))):
        env = _env(task__target_position=position, task__target_rpy=rpy)
        renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
        renderer.update()  # no GL needed
        model, data = renderer.model, renderer.data
        ghost = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "target_ghost")
        np.testing.assert_allclose(data.xpos[ghost], position, atol=1e-12)
        np.testing.assert_allclose(data.xpos[ghost], env.task.target.load_position, atol=1e-12)
        np.testing.assert_allclose(data.xmat[ghost].reshape(3, 3), env.task.target.load_rotation, atol=1e-9)
        for i, agent in enumerate(env.possible_agents):
            marker = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"equilibrium_{agent}")
            np.testing.assert_allclose(data.xpos[marker], env.task.target.robot_positions[i], atol=1e-12)
        poses.append(data.xpos[ghost].copy())
        env.close()
    assert np.linalg.norm(poses[0] - poses[1]) > 1.0


def test_without_a_task_the_ghost_is_at_theorem_1_for_the_config():
    env = _env(task__target_position=(1.0, -1.0, 0.5))
    renderer = EnvRenderer(env.physics, "rgb_array")
    renderer.update()
    np.testing.assert_allclose(renderer.target().load_position, [1.0, -1.0, 0.5])
    np.testing.assert_allclose(renderer.target().robot_positions, env.task.target.robot_positions, atol=1e-12)
    env.close()


def test_the_ghost_follows_a_moving_reference():
    env = _env(scenario="paper_transport")
    renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
    ghost = mujoco.mj_name2id(renderer.model, mujoco.mjtObj.mjOBJ_BODY, "target_ghost")
    renderer.update()
    start = renderer.data.xpos[ghost].copy()
    np.testing.assert_allclose(start, env.task.reference.pose(0.0)[0], atol=1e-12)
    for _ in range(100):
        env.step({agent: np.zeros(3, dtype=np.float32) for agent in env.agents})
    renderer.update()
    np.testing.assert_allclose(renderer.data.xpos[ghost], env.task.reference.pose(env.physics.time)[0], atol=1e-9)
    assert np.linalg.norm(renderer.data.xpos[ghost] - start) > 1e-3
    env.close()


def test_tension_rgba_runs_from_grey_through_amber_to_red():
    assert tension_rgba(0.0, 40.0) == SLACK_RGBA
    assert tension_rgba(-3.0, 40.0) == SLACK_RGBA
    assert tension_rgba(float("nan"), 40.0) == SLACK_RGBA
    np.testing.assert_allclose(tension_rgba(1e-9, 40.0), TAUT_RGBA, atol=1e-9)
    np.testing.assert_allclose(tension_rgba(40.0, 40.0), BREAKING_RGBA)
    np.testing.assert_allclose(tension_rgba(400.0, 40.0), BREAKING_RGBA)
    reds = [tension_rgba(t, 40.0)[0] - tension_rgba(t, 40.0)[1] for t in (1.0, 10.0, 20.0, 39.0)]
    assert reds == sorted(reds) and reds[0] < reds[-1]  # redder as the tension grows


def _hang_robots(env, tensions):
    """Put robot i straight above its anchor, its cable stretched to tension[i] [N]."""
    physics = env.physics
    physics.set_state(env.physics.robot_positions(), [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    anchors = physics.anchor_positions()
    robots = []
    for anchor, cable, tension in zip(anchors, env.config.cables, tensions):
        length = cable.rest_length + max(tension, 0.0) / cable.stiffness if tension > 0 else 0.5 * cable.rest_length
        robots.append(anchor + [0.0, 0.0, length])
    physics.set_state(np.array(robots), [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("tensions", [(0.0, 20.0), (5.0, 39.0), (-1.0, 0.0)])
def test_cable_colour_follows_the_tension(tensions):
    env = _env()
    _hang_robots(env, tensions)
    renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
    renderer.update()
    # the renderer's tension is the physics' own cable force
    np.testing.assert_allclose(renderer.tensions(), np.linalg.norm(env.physics.cable_forces(), axis=1), atol=1e-9)
    np.testing.assert_allclose(renderer.tensions(), [max(t, 0.0) for t in tensions], atol=1e-9)
    for agent, tension, cable in zip(env.possible_agents, tensions, env.config.cables):
        tendon = mujoco.mj_name2id(renderer.model, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{agent}")
        np.testing.assert_allclose(renderer.model.tendon_rgba[tendon], tension_rgba(tension, cable.breaking_tension),
                                   atol=1e-6)
        if tension <= 0:
            np.testing.assert_allclose(renderer.model.tendon_rgba[tendon], SLACK_RGBA, atol=1e-6)
    env.close()


def test_tracking_view_fits_the_points():
    points = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    lookat, distance = tracking_view(points, margin=0.0, fovy=90.0)
    np.testing.assert_allclose(lookat, [1.0, 0.0, 0.5])
    radius = 0.5 * math.sqrt(4.0 + 1.0)
    np.testing.assert_allclose(distance, rendering.TRACK_MARGIN * radius / math.sin(math.pi / 4))
    far, far_distance = tracking_view(points + [3.0, 3.0, 2.0], margin=0.0, fovy=90.0)
    np.testing.assert_allclose(far, lookat + [3.0, 3.0, 2.0])
    assert far_distance == pytest.approx(distance)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, words", [
    ({"mode": "rgb"}, "render mode"),
    ({"width": 0}, "render_width"),
    ({"width": MAX_FRAME_WIDTH + 1}, "render_width"),
    ({"height": MAX_FRAME_HEIGHT + 1}, "render_height"),
    ({"width": 320.5}, "render_width"),
    ({"height": True}, "render_height"),
    ({"camera": "nope"}, "camera"),
    ({"camera": "x" * 500}, "camera"),
    ({"show_forces": "yes"}, "show_forces"),
    ({"shadows": 1}, "shadows"),
    ({"ghost_hint": None}, "ghost_hint"),
])
def test_bad_renderer_arguments_are_value_errors(kwargs, words):
    env = _env()
    arguments = {"mode": "rgb_array", **kwargs}
    with pytest.raises(ValueError, match=words) as error:
        EnvRenderer(env.physics, **arguments)
    assert len(str(error.value)) < 300  # the value is quoted short
    if not {"show_forces", "shadows", "ghost_hint"} & set(kwargs):  # the constructor's own check says the same
        with pytest.raises(ValueError, match=words):
            validate_render_options(**arguments)
    env.close()


def test_validate_render_options_returns_the_camera():
    assert validate_render_options("rgb_array") == "track"
    assert validate_render_options("human", 16, MAX_FRAME_HEIGHT, "top") == "top"
    with pytest.raises(ValueError, match="camera"):
        validate_render_options("rgb_array", camera=["side"])


# ---------------------------------------------------------------------------- human mode
def test_display_problem_names_the_fix():
    egl = display_problem({"MUJOCO_GL": "egl", "DISPLAY": ":0"}, "linux")
    assert egl is not None and "MUJOCO_GL" in egl and "rgb_array" in egl
    headless = display_problem({}, "linux")
    assert headless is not None and "DISPLAY" in headless and "MUJOCO_GL=egl" in headless
    assert display_problem({"DISPLAY": ":0"}, "linux") is None
    assert display_problem({"WAYLAND_DISPLAY": "wayland-0"}, "linux") is None
    assert display_problem({}, "win32") is None


def test_human_mode_without_a_display_raises_a_clear_error(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")  # what this machine has: no viewer possible
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    renderer = EnvRenderer(env.physics, "human", task=env.task)
    with pytest.raises(RuntimeError, match="MUJOCO_GL") as error:
        renderer.render()
    assert "rgb_array" in str(error.value)
    renderer.close()
    env.close()


class _FakeViewer:
    def __init__(self, model, data):
        self.model, self.data = model, data
        self.cam = mujoco.MjvCamera()
        self.syncs, self.locks, self.closed, self.running = [], 0, False, True

    def is_running(self):
        return self.running

    def lock(self):
        viewer = self

        class _Lock:
            def __enter__(self):
                viewer.locks += 1

            def __exit__(self, *exc):
                return False
        return _Lock()

    def sync(self):
        self.syncs.append((float(self.data.time), self.data.qpos.copy()))

    def close(self):
        self.closed = True


def test_human_mode_syncs_the_viewer_at_the_control_rate():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    viewers, sleeps = [], []
    wall = [100.0]

    def launcher(model, data):
        viewers.append(_FakeViewer(model, data))
        return viewers[-1]

    renderer = EnvRenderer(env.physics, "human", task=env.task, launcher=launcher,
                           clock=lambda: wall[0], sleep=sleeps.append)
    assert renderer.render() is None
    for _ in range(3):
        env.step({agent: np.zeros(3, dtype=np.float32) for agent in env.agents})
        assert renderer.render() is None
    assert len(viewers) == 1  # one window for the whole run
    viewer = viewers[0]
    assert viewer.data is renderer.data and viewer.data is not env.data  # the viewer shows a copy
    assert len(viewer.syncs) == 4 and viewer.locks == 4
    np.testing.assert_allclose([t for t, _ in viewer.syncs], [0.0, env.dt, 2 * env.dt, 3 * env.dt], atol=1e-12)
    np.testing.assert_array_equal(viewer.syncs[-1][1], env.data.qpos)
    # the wall clock stood still: each frame waits the simulated time gained since the first
    np.testing.assert_allclose(sleeps, [env.dt, 2 * env.dt, 3 * env.dt], atol=1e-9)
    # the camera follows the system
    lookat, _ = tracking_view(renderer._points(), renderer._margin)
    np.testing.assert_allclose(viewer.cam.lookat, lookat)
    # a closed window: the episode carries on without syncing
    viewer.running = False
    env.step({agent: np.zeros(3, dtype=np.float32) for agent in env.agents})
    renderer.render()
    assert len(viewer.syncs) == 4
    renderer.close()
    assert viewer.closed
    env.close()


def test_human_mode_pacing_restarts_after_a_reset_and_when_behind():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)
    sleeps, wall = [], [0.0]
    renderer = EnvRenderer(env.physics, "human", launcher=_FakeViewer, clock=lambda: wall[0], sleep=sleeps.append)
    renderer._pace(1.0)
    wall[0] = 0.5
    renderer._pace(1.2)  # 0.2 s simulated in 0.5 s: behind, no sleep, and the origin restarts
    assert sleeps == []
    wall[0] = 0.55
    renderer._pace(1.3)  # 0.1 s simulated in 0.05 s since the restart
    np.testing.assert_allclose(sleeps, [0.05])
    renderer._pace(0.0)  # a reset rewound the clock
    wall[0] = 0.56
    renderer._pace(0.02)
    np.testing.assert_allclose(sleeps, [0.05, 0.01])
    env.close()


def test_a_failing_viewer_says_what_to_do():
    env = cable_comanip_env.parallel_env()
    env.reset(seed=0)

    def launcher(model, data):
        raise RuntimeError("`launch_passive` requires that the Python script be run under `mjpython` on macOS")

    renderer = EnvRenderer(env.physics, "human", launcher=launcher)
    with pytest.raises(RuntimeError, match="mjpython"):
        renderer.render()
    env.close()


# ---------------------------------------------------------------------------- videos


def _needs_video():
    pytest.importorskip("imageio")
    pytest.importorskip("imageio_ffmpeg")


def test_video_writer_refuses_bad_input(tmp_path):
    from cable_comanip_env.tools.video import VideoWriter

    with pytest.raises(ValueError, match="mp4"):
        VideoWriter(tmp_path / "x.avi", 50)
    with pytest.raises(ValueError, match="does not exist"):
        VideoWriter(tmp_path / "missing" / "x.mp4", 50)
    for fps in (0, -1, float("nan"), True):
        with pytest.raises(ValueError, match="fps"):
            VideoWriter(tmp_path / "x.mp4", fps)


def test_missing_imageio_is_an_actionable_import_error(monkeypatch, tmp_path):
    import sys

    from cable_comanip_env.tools.video import VideoWriter

    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    with pytest.raises(ImportError, match=r"pip install 'cable-comanip-env\[video\]'"):
        VideoWriter(tmp_path / "x.mp4", 50)


def test_write_video_round_trips_frames(tmp_path):
    _needs_video()
    from cable_comanip_env.tools.video import read_video_frames, write_video

    frames = [np.full((48, 64, 3), 40 * k, dtype=np.uint8) for k in range(5)]
    assert write_video(tmp_path / "ramp.mp4", frames, fps=10) == 5
    decoded = read_video_frames(tmp_path / "ramp.mp4")
    assert len(decoded) == 5 and decoded[0].shape == (48, 64, 3)
    np.testing.assert_allclose([f.mean() for f in decoded], [40 * k for k in range(5)], atol=4.0)


@needs_gl
def test_evaluate_video_writes_one_readable_mp4_per_episode_with_steps_plus_one_frames(tmp_path, capsys):
    _needs_video()
    from cable_comanip_env.tools.cli import main
    from cable_comanip_env.tools.video import read_video_frames

    out = tmp_path / "videos"
    code = main(["evaluate", "--internal-forces", "1.5", "-1", "--seeds", "1", "--set", "task.time_limit=0.1",
                 "--no-progress", "--video", str(out), "--video-fps", "50", "--video-width", "320",
                 "--video-height", "240", "--json", str(tmp_path / "r.json")])  # small frames: software GL is slow
    assert code == 0
    assert "videos: 4 mp4 files" in capsys.readouterr().out
    import json

    cases = json.loads((tmp_path / "r.json").read_text())["cases"]
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"tL{f}_{n}.mp4" for f in ("+1.5", "-1") for n in ("seed0", "near"))
    for case, force in zip(cases, ("+1.5", "-1")):
        for episode, name in zip(case["episodes"], ("seed0", "near"), strict=True):
            frames = read_video_frames(out / f"tL{force}_{name}.mp4")
            assert len(frames) == episode["steps"] + 1 == 6
            assert frames[0].shape == (240, 320, 3)
            assert _dominant_fraction(frames[-1]) < 0.6


def test_evaluate_video_into_a_file_is_refused(tmp_path, capsys):
    from cable_comanip_env.tools.cli import main

    target = tmp_path / "file.mp4"
    target.write_text("x")
    assert main(["evaluate", "--internal-forces", "1.5", "--seeds", "1", "--set", "task.time_limit=0.1",
                 "--no-progress", "--video", str(target)]) == 2
    assert "--video" in capsys.readouterr().err
    assert target.read_text() == "x"


@needs_gl
def test_gymnasium_record_video_works_on_a_view(tmp_path):
    _needs_video()
    pytest.importorskip("moviepy", reason="gymnasium's RecordVideo writes through moviepy")
    from gymnasium.wrappers import RecordVideo

    from cable_comanip_env.envs.views import SlaveOnlyView

    view = SlaveOnlyView(render_mode="rgb_array", task__time_limit=0.2)
    env = RecordVideo(view, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    assert len(env.recorded_frames) == 11  # RecordVideo takes the reset frame and one per step: steps + 1
    env.close()
    files = list((tmp_path / "videos").glob("*.mp4"))
    assert len(files) == 1
    from cable_comanip_env.tools.video import read_video_frames

    frames = read_video_frames(files[0])
    assert len(frames) in (10, 11)  # moviepy's encoder may drop the last of the 11 frames
    assert frames[0].shape == (480, 640, 3) and _dominant_fraction(frames[0]) < 0.6


# ---------------------------------------------------------------------------- the scene's looks are physics-free
@pytest.mark.parametrize("robot_model", ["double_integrator", "quadrotor"])
def test_the_looks_add_no_mass_no_contacts_and_no_degrees_of_freedom(robot_model):
    env = cable_comanip_env.parallel_env(robot_model=robot_model)
    model = env.physics.model
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    visual = ["target_ghost"] + [f"equilibrium_{agent}" for agent in env.possible_agents]
    for name in visual:
        body = model.body(name)
        assert int(model.body_mocapid[body.id]) >= 0 and float(body.mass[0]) == 0.0
        assert int(model.body_jntnum[body.id]) == 0
    assert model.nmocap == len(visual)
    # the degrees of freedom are the robots' and the load's only (3 slides + a ball for the load)
    robot_dofs = 3 if robot_model == "double_integrator" else 6
    assert model.nv == 2 * robot_dofs + 6
    floor = model.geom("floor")
    assert float(floor.pos[2]) == env.config.task.workspace_low[2]
    env.close()


@needs_gl
def test_quadrotor_frames_show_the_beam():
    env = _env(robot_model="quadrotor")
    renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
    try:
        frame = renderer.render()
        assert _dominant_fraction(frame) < 0.6
        beam, ghost = _geom_pixels(renderer, "beam", "target_ghost_beam")
        assert beam > 100 and ghost > 100
    finally:
        renderer.close()
        env.close()


@needs_gl
@pytest.mark.parametrize("env_id", [None, "CableComanip/SlaveOnly-v0"])
def test_the_env_and_the_views_take_the_render_keywords(env_id):
    """render_width/render_height/camera reach the renderer from the env's (or a view's) constructor."""
    import gymnasium as gym

    keywords = dict(render_mode="rgb_array", render_width=320, render_height=240, camera="side")
    env = cable_comanip_env.parallel_env(**keywords) if env_id is None else gym.make(env_id, **keywords)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize("keywords, message", [
    ({"camera": "nowhere"}, "camera"), ({"render_width": 3}, "width"), ({"render_height": 10**6}, "height")])
def test_bad_render_keywords_fail_at_construction(keywords, message):
    with pytest.raises(ValueError, match=message):
        cable_comanip_env.parallel_env(render_mode="rgb_array", **keywords)


# ---------------------------------------------------------------------------- quadrotor looks, the off-frame ghost
def _body_pixels(renderer: EnvRenderer, body: str) -> np.ndarray:
    """The (row, column) pixels of the renderer's frame that show any geom of `body` (segmentation)."""
    renderer.update()
    gl = mujoco.Renderer(renderer.model, renderer.height, renderer.width)
    try:
        gl.enable_segmentation_rendering()
        gl.update_scene(renderer.data, camera=renderer._camera())
        ids = gl.render()
    finally:
        gl.close()
    model = renderer.model
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(body).id]
    shown = np.isin(ids[..., 0], geoms) & (ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
    return np.argwhere(shown)


def test_quadrotors_wear_the_colours_of_the_ideal_robots():
    ideal = cable_comanip_env.parallel_env().physics.model
    quadrotor = cable_comanip_env.parallel_env(robot_model="quadrotor").physics.model
    for agent in ("master", "slave"):
        colour = ideal.geom(f"{agent}_body").rgba
        for part in ("body", "arm_a", "arm_b"):
            np.testing.assert_array_equal(quadrotor.geom(f"{agent}_{part}").rgba, colour)
        for rotor in range(4):
            np.testing.assert_array_equal(quadrotor.geom(f"{agent}_rotor_{rotor}").rgba[:3], colour[:3])
    assert not np.array_equal(ideal.geom("master_body").rgba, ideal.geom("slave_body").rgba)


@needs_gl
def test_a_quadrotor_frame_shows_each_robot_in_its_colour_at_its_place_and_size():
    sizes = {}
    for robot_model in ("double_integrator", "quadrotor"):
        env = _env(robot_model=robot_model)
        renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
        try:
            frame = renderer.render()
            for agent in ("master", "slave"):
                pixels = _body_pixels(renderer, agent)
                sizes[robot_model, agent] = int(np.ptp(pixels[:, 1])) + 1  # its width in the frame [pixels]
                if robot_model != "quadrotor":
                    continue
                column, row, depth = project(renderer.data.xpos[renderer.model.body(agent).id],
                                             renderer.view_camera(), renderer.width, renderer.height)
                assert depth > 0
                # the projection lands on the robot's own pixels (the segmentation's centre)
                np.testing.assert_allclose(pixels.mean(axis=0), [row, column], atol=3.0)
                c, r = int(round(column)), int(round(row))
                window = frame[max(r - 25, 0):r + 26, max(c - 25, 0):c + 26]
                colour = renderer.model.geom(f"{agent}_body").rgba
                coloured = frame_colours(window, colour) * window.shape[0] * window.shape[1]
                assert coloured >= 40, f"{agent}: {coloured:.0f} pixels of its colour near it"
        finally:
            renderer.close()
            env.close()
    for agent in ("master", "slave"):  # as wide as the ideal robot of the same agent (rotor disc included)
        assert sizes["quadrotor", agent] >= 0.9 * sizes["double_integrator", agent] >= 25, sizes


def test_edge_hint_is_none_in_frame_and_on_the_border_towards_the_ghost_outside():
    width, height = 640, 480
    assert edge_hint(320.0, 240.0, 2.0, width, height) is None
    assert edge_hint(0.0, 0.0, 2.0, width, height) is None and edge_hint(639.9, 479.9, 2.0, width, height) is None
    tip, direction = edge_hint(1000.0, 240.0, 2.0, width, height)  # far right, level with the centre
    np.testing.assert_allclose(tip, [width - HINT_INSET, 240.0])
    np.testing.assert_allclose(direction, [1.0, 0.0])
    tip, direction = edge_hint(320.0, -500.0, 2.0, width, height)  # above
    np.testing.assert_allclose(tip, [320.0, HINT_INSET])
    np.testing.assert_allclose(direction, [0.0, -1.0])
    tip, direction = edge_hint(320.0 - 3000.0, 240.0 + 3000.0, 2.0, width, height)  # down-left, on the diagonal
    np.testing.assert_allclose(direction, np.array([-1.0, 1.0]) / math.sqrt(2.0))
    assert tip[0] > HINT_INSET - 1e-9 and tip[1] == pytest.approx(height - HINT_INSET)
    np.testing.assert_allclose(tip[0] - 320.0, -(tip[1] - 240.0))
    # behind the camera: a hint even where the mirrored point falls inside the frame
    tip, direction = edge_hint(400.0, 240.0, -1.0, width, height)
    np.testing.assert_allclose(tip, [width - HINT_INSET, 240.0])
    tip, direction = edge_hint(320.0, 240.0, -1.0, width, height)  # exactly behind: straight down
    np.testing.assert_allclose(tip, [320.0, height - HINT_INSET])


def test_draw_hint_paints_an_arrow_at_the_tip_pointing_along_the_direction():
    frame = np.zeros((480, 640, 3), np.uint8)
    draw_hint(frame, np.array([637.0, 240.0]), np.array([1.0, 0.0]))
    green = np.argwhere((frame == HINT_RGB).all(axis=-1))
    assert len(green) > 100
    assert green[:, 1].max() <= 637 and green[:, 1].min() > 637 - 0.08 * 480 - 1  # behind the tip, one length
    assert abs(green[:, 0].mean() - 240.0) < 1.0  # symmetric about the direction
    # the head (its back half) is wider than the shaft behind it
    length = 0.08 * 480
    head = green[(green[:, 1] > 637 - 0.55 * length) & (green[:, 1] < 637 - 0.35 * length)]
    shaft = green[green[:, 1] < 637 - 0.65 * length]
    assert np.ptp(head[:, 0]) > 2 * np.ptp(shaft[:, 0])


def _hint_pixels(frame: np.ndarray, tip: np.ndarray, radius: float = 45.0) -> int:
    rows, columns = np.nonzero((np.abs(frame.astype(int) - HINT_RGB) <= 2).all(axis=-1))
    return int(np.sum(np.hypot(columns - tip[0], rows - tip[1]) < radius))


@needs_gl
@pytest.mark.parametrize("camera, load_position", [("track", (3.0, 3.0, 2.0)), ("top", (4.0, -3.0, 2.0))])
def test_an_off_frame_ghost_gets_an_arrow_at_the_edge(camera, load_position):
    env = _at(_env(), load_position)  # the target ([0.3, 0.3, 0.2] m) is far out of this frame
    renderer = EnvRenderer(env.physics, "rgb_array", camera=camera, task=env.task)
    try:
        frame = renderer.render()
        column, row, depth = project(env.target.load_position, renderer.view_camera(), 640, 480)
        assert not (depth > 0 and 0 <= column < 640 and 0 <= row < 480)
        tip, direction = renderer.off_frame_hint()
        on_border = min(tip[0], 640 - tip[0], tip[1], 480 - tip[1])
        assert on_border == pytest.approx(HINT_INSET)
        assert _hint_pixels(frame, tip) > 100
        renderer.ghost_hint = False
        assert _hint_pixels(renderer.render(), tip) < 5  # the arrow is the hint's, not the scene's
    finally:
        renderer.close()
        env.close()


@needs_gl
def test_an_in_frame_ghost_gets_no_hint():
    env = _env()
    renderer = EnvRenderer(env.physics, "rgb_array", task=env.task)
    try:
        frame = renderer.render()
        assert renderer.off_frame_hint() is None
        renderer.ghost_hint = False
        np.testing.assert_array_equal(renderer.render(), frame)
    finally:
        renderer.close()
        env.close()

"""Rendering of the env: RGB frames (``render_mode="rgb_array"``) and MuJoCo's viewer (``"human"``).

:class:`EnvRenderer` draws the scene of :mod:`cable_comanip_env.sim.scene` from a private copy of
the state (``MjData`` of its own: drawing never touches the env's data): before each frame it
copies qpos/qvel, places the target ghost and the equilibrium markers (mocap bodies) at the
desired pose, colours each cable by its tension (:func:`tension_rgba`, written to the model's
``tendon_rgba``, a drawing-only field) and, if asked, adds the cable-force arrows. When the
ghost's centre is out of an ``rgb_array`` frame (far from the target, or behind the camera), a
green arrow at the frame's edge points to it (:func:`project`, :func:`edge_hint`, :func:`draw_hint`).

Cameras (:data:`CAMERAS`): ``"track"`` (default) is a free camera aimed at the centre of the
box around the load, the anchors and the robots, at a distance that keeps that box in frame
(:func:`tracking_view`), so the system stays framed anywhere in the workspace; ``"side"`` and
``"top"`` ride with the load at a fixed offset; ``"overview"`` is fixed in the world.

MuJoCo renders offscreen through OpenGL: on a machine without a display set ``MUJOCO_GL=egl``
(GPU or Mesa's EGL) or ``MUJOCO_GL=osmesa`` (software) before mujoco is imported. ``human``
mode opens ``mujoco.viewer.launch_passive`` (GLFW, needs a display, and ``MUJOCO_GL`` unset or
``glfw``) and paces ``render()`` calls to real time at the control rate.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any, Callable, List, Mapping, Optional, Sequence, Tuple

import mujoco
import numpy as np

from cable_comanip_env.core.statics import Equilibrium, equilibrium
from cable_comanip_env.core.validation import quote
from cable_comanip_env.envs.fork_safety import check_gl_usable, mark_gl_used
from cable_comanip_env.sim.scene import FOVY, MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH

#: Frame size of ``rgb_array`` frames by default [pixels].
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480
#: Smallest frame side [pixels].
MIN_FRAME_SIDE = 16
#: The default camera: the tracking free camera.
DEFAULT_CAMERA = "track"
#: Camera names ``camera=`` accepts: the tracking camera and the model's named cameras.
CAMERAS = ("track", "side", "top", "overview")
RENDER_MODES = ("rgb_array", "human")

#: Cable colours: slack (tension 0), just taut, and at the breaking tension (RGBA).
SLACK_RGBA = (0.55, 0.55, 0.55, 1.0)
TAUT_RGBA = (0.95, 0.8, 0.25, 1.0)
BREAKING_RGBA = (0.9, 0.05, 0.05, 1.0)

#: Tracking view: azimuth and elevation [deg] (MuJoCo's convention: azimuth 90 looks along +y).
TRACK_AZIMUTH, TRACK_ELEVATION = 60.0, -25.0
#: Tracking view: margin on the distance that just fits the system's bounding sphere.
TRACK_MARGIN = 1.0
#: Cable-force arrows: length per newton [m/N] and shaft radius [m].
FORCE_SCALE, FORCE_ARROW_RADIUS = 0.05, 0.02
#: ``human`` mode: a viewer more than this behind real time [s] stops catching up.
MAX_LAG = 0.25
#: Off-frame ghost hint: the arrow's length as a fraction of the frame's smaller side (at least
#: :data:`MIN_HINT_LENGTH` pixels), and the gap between its tip and the frame's edge [pixels].
HINT_LENGTH, MIN_HINT_LENGTH, HINT_INSET = 0.08, 8.0, 3.0
#: The hint's colours: the ghost's green, opaque, on a dark outline (RGB, 0-255).
HINT_RGB, HINT_OUTLINE_RGB = (51, 230, 89), (15, 20, 25)


def tension_rgba(tension: float, breaking_tension: float) -> Tuple[float, float, float, float]:
    """The colour of a cable at `tension` [N]: grey when slack, amber when just taut, red at
    ``breaking_tension`` [N] (linear in between, red beyond)."""
    if not tension > 0.0:  # slack, or NaN: no information is drawn as slack
        return SLACK_RGBA
    s = min(tension / breaking_tension, 1.0)
    return tuple(a + s * (b - a) for a, b in zip(TAUT_RGBA, BREAKING_RGBA))  # type: ignore[return-value]


def tracking_view(points: np.ndarray, margin: float = 0.25, fovy: float = FOVY) -> Tuple[np.ndarray, float]:
    """Where the tracking camera looks and from how far: (lookat [m], distance [m]).

    Args:
        points: (K, 3) world positions to keep in frame [m] (load, anchors, robots).
        margin: added to the radius of their bounding sphere [m] (the robots' size).
        fovy: vertical field of view [deg]; the distance fits the sphere in it (the frame's
            width is the larger side, so the sphere fits horizontally too).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    radius = 0.5 * float(np.linalg.norm(high - low)) + margin
    return centre, TRACK_MARGIN * radius / math.sin(math.radians(fovy) / 2.0)


def project(point: Sequence[float], camera: Any, width: int, height: int) -> Tuple[float, float, float]:
    """Where a world point lands in a frame: (column, row, depth).

    Args:
        point: a world position [m].
        camera: the scene's OpenGL camera after ``update_scene`` (``mujoco.MjvGLCamera``:
            position, forward and up axes, frustum), as the frame was drawn.
        width, height: the frame's size [pixels].

    Returns:
        The column and row [pixels, from the top-left corner; the frame holds [0, width) x [0, height)]
        and the depth along the view axis [m]. A point behind the camera (depth <= 0) is projected
        as if mirrored in front of it (with |depth|), so the direction from the frame's centre still
        says which way to turn.
    """
    forward = np.asarray(camera.forward, dtype=float)
    up = np.asarray(camera.up, dtype=float)
    right = np.cross(forward, up)
    relative = np.asarray(point, dtype=float) - np.asarray(camera.pos, dtype=float)
    depth = float(relative @ forward)
    near = float(camera.frustum_near)
    scale = near / max(abs(depth), 1e-9)
    x, y = float(relative @ right) * scale, float(relative @ up) * scale  # on the near plane
    bottom, top = float(camera.frustum_bottom), float(camera.frustum_top)
    # MuJoCo's renderer takes the frustum's half-width from the aspect ratio when the scene gives none.
    half_width = float(camera.frustum_width) or 0.5 * (width / height) * (top - bottom)
    centre = float(camera.frustum_center)
    column = (x - (centre - half_width)) / (2.0 * half_width) * width
    row = (top - y) / (top - bottom) * height
    return column, row, depth


def edge_hint(column: float, row: float, depth: float, width: int, height: int,
              inset: float = HINT_INSET) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Where to point at an off-frame object (the target ghost) from the frame's edge.

    Args:
        column, row, depth: the object's projection (:func:`project`).
        width, height: the frame's size [pixels].
        inset: the gap between the hint's tip and the frame's edge [pixels].

    Returns:
        None if the object is in frame (in front of the camera, inside [0, width) x [0, height));
        else (tip, direction): the point [column, row] on the frame's border, `inset` inside it,
        on the ray from the frame's centre towards the object, and that ray's unit direction
        (straight down for an object exactly behind the camera's axis).
    """
    if depth > 0.0 and 0.0 <= column < width and 0.0 <= row < height:
        return None
    centre = np.array([0.5 * width, 0.5 * height])
    offset = np.array([column, row], dtype=float) - centre
    length = float(np.linalg.norm(offset))
    direction = offset / length if length > 1e-9 and math.isfinite(length) else np.array([0.0, 1.0])
    half = np.maximum(centre - inset, 0.0)
    # the ray leaves the inset box where it first meets a side
    reach = min(half[k] / abs(direction[k]) for k in (0, 1) if abs(direction[k]) > 1e-12)
    return centre + reach * direction, direction


def _fill_triangle(frame: np.ndarray, corners: np.ndarray, rgb: Sequence[int]) -> None:
    """Paint the pixels whose centres lie in a triangle (corners: (3, 2) [column, row])."""
    height, width = frame.shape[:2]
    low = np.clip(np.floor(corners.min(axis=0)).astype(int), 0, [width - 1, height - 1])
    high = np.clip(np.ceil(corners.max(axis=0)).astype(int), 0, [width - 1, height - 1])
    columns, rows = np.meshgrid(np.arange(low[0], high[0] + 1) + 0.5, np.arange(low[1], high[1] + 1) + 0.5)
    a, b, c = corners

    def side(p, q):  # which side of the edge p -> q each pixel centre is on
        return (q[0] - p[0]) * (rows - p[1]) - (q[1] - p[1]) * (columns - p[0])

    sides = np.stack([side(a, b), side(b, c), side(c, a)])
    inside = (sides >= 0).all(axis=0) | (sides <= 0).all(axis=0)
    frame[low[1]:high[1] + 1, low[0]:high[0] + 1][inside] = rgb


def _arrow_triangles(tip: np.ndarray, direction: np.ndarray, length: float, inset: float) -> List[np.ndarray]:
    """An arrow (a head of about half its length, a shaft behind) as triangles (3, 2); `inset`
    [fraction of the length] shrinks it inside the full-size one (for the fill over the outline)."""
    normal = np.array([-direction[1], direction[0]])
    head, half_head, half_shaft = 0.55 * length, 0.3 * length, 0.12 * length
    apex = tip - 2.0 * inset * length * direction
    base = tip - head * direction
    shrink = (head - 2.0 * inset * length) / head  # the head's sides move in parallel
    side = half_head * shrink - inset * length
    shaft_end = tip - (1.0 - inset) * length * direction
    shaft = half_shaft - inset * length
    quad = [base + shaft * normal, base - shaft * normal, shaft_end - shaft * normal, shaft_end + shaft * normal]
    return [np.array([apex, base + side * normal, base - side * normal]),
            np.array(quad[:3]), np.array([quad[0], quad[2], quad[3]])]


def draw_hint(frame: np.ndarray, tip: np.ndarray, direction: np.ndarray) -> None:
    """Draw an arrow on `frame` (in place) with its tip at `tip`, pointing along `direction` (unit,
    [column, row]): :data:`HINT_RGB` on a :data:`HINT_OUTLINE_RGB` outline, :data:`HINT_LENGTH` of
    the frame's smaller side long (at least :data:`MIN_HINT_LENGTH` pixels)."""
    length = max(HINT_LENGTH * min(frame.shape[:2]), MIN_HINT_LENGTH)
    for inset, rgb in ((0.0, HINT_OUTLINE_RGB), (0.05, HINT_RGB)):
        for triangle in _arrow_triangles(np.asarray(tip, dtype=float), np.asarray(direction, dtype=float),
                                         length, inset):
            _fill_triangle(frame, triangle, rgb)


def display_problem(environ: Optional[Mapping[str, str]] = None, platform: Optional[str] = None) -> Optional[str]:
    """Why MuJoCo's interactive viewer cannot open here, with the fix; None if it may.

    Args:
        environ: the environment variables (default ``os.environ``).
        platform: ``sys.platform`` by default.
    """
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    backend = environ.get("MUJOCO_GL", "").strip().lower()
    if backend in ("egl", "osmesa"):
        return (f"render_mode='human' opens MuJoCo's viewer (a GLFW window), but MUJOCO_GL={backend} selects "
                "headless offscreen rendering: unset MUJOCO_GL (or set MUJOCO_GL=glfw) on a machine with a "
                "display, or use render_mode='rgb_array' (frames, videos: cable-comanip evaluate --video DIR)")
    if platform.startswith("linux") and not environ.get("DISPLAY") and not environ.get("WAYLAND_DISPLAY"):
        return ("render_mode='human' needs a display for MuJoCo's viewer and neither DISPLAY nor WAYLAND_DISPLAY "
                "is set: run it in a desktop session (or ssh -X, or xvfb-run), or on a headless machine use "
                "render_mode='rgb_array' with MUJOCO_GL=egl (or osmesa) and write videos with "
                "cable-comanip evaluate --video DIR")
    return None


def available_render_modes(environ: Optional[Mapping[str, str]] = None, platform: Optional[str] = None) -> List[str]:
    """The render modes an env instance lists in ``metadata["render_modes"]``: the ones that can work here
    (the classes list every mode they accept, :data:`RENDER_MODES`, which ``gym.make`` reads: it
    passes ``"human"`` on to the env rather than wrapping it in ``HumanRendering``).

    ``"rgb_array"`` always (offscreen; headless with ``MUJOCO_GL=egl`` or ``osmesa``); ``"human"``
    only where MuJoCo's viewer may open (:func:`display_problem` is None: a display on Linux,
    macOS, Windows; ``MUJOCO_GL`` not headless). Conformance checkers (PettingZoo's
    ``render_test``, Gymnasium's ``check_env``) open every listed mode, so on a headless machine
    they test ``rgb_array`` only. ``render_mode="human"`` is still accepted everywhere
    (:data:`RENDER_MODES`); without a display its ``render()`` raises the ``RuntimeError`` of
    :func:`display_problem`.

    Args:
        environ, platform: as :func:`display_problem`.
    """
    return [mode for mode in RENDER_MODES if mode != "human" or display_problem(environ, platform) is None]


def validate_render_options(mode: Any, width: Any = DEFAULT_WIDTH, height: Any = DEFAULT_HEIGHT,
                            camera: Any = None) -> str:
    """Check the env's render options (for its constructor: bad ones fail before any episode).

    Returns:
        The camera name (:data:`DEFAULT_CAMERA` for None).

    Raises:
        ValueError: a mode not in :data:`RENDER_MODES`, a frame side that is not an integer
            from :data:`MIN_FRAME_SIDE` to the offscreen buffer's, or a camera not in :data:`CAMERAS`.
    """
    if mode not in RENDER_MODES:
        raise ValueError(f"render mode {quote(mode)}; expected one of {list(RENDER_MODES)}")
    for name, value, largest in (("render_width", width, MAX_FRAME_WIDTH),
                                 ("render_height", height, MAX_FRAME_HEIGHT)):
        integer = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
        if not integer or not MIN_FRAME_SIDE <= value <= largest:
            raise ValueError(f"{name}={quote(value)}; expected an integer from {MIN_FRAME_SIDE} to {largest} "
                             "pixels (the offscreen buffer's size)")
    camera = DEFAULT_CAMERA if camera is None else camera
    if not isinstance(camera, str) or camera not in CAMERAS:
        raise ValueError(f"camera={quote(camera)}; expected one of {list(CAMERAS)}")
    return camera


def _launch_passive(model: mujoco.MjModel, data: mujoco.MjData) -> Any:
    # mujoco.viewer loads GLFW, which a headless (rgb_array) process must never need.
    import mujoco.viewer

    return mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)


class EnvRenderer:
    """Renders one env's physics; created on the env's first ``render()`` call.

    Args:
        physics: the env's :class:`~cable_comanip_env.sim.physics.CablePhysics`.
        mode: ``"rgb_array"`` or ``"human"``.
        width, height: frame size [pixels], from :data:`MIN_FRAME_SIDE` to the offscreen
            buffer's :data:`~cable_comanip_env.sim.scene.MAX_FRAME_WIDTH` x
            :data:`~cable_comanip_env.sim.scene.MAX_FRAME_HEIGHT` (``rgb_array``).
        camera: one of :data:`CAMERAS`, or None for :data:`DEFAULT_CAMERA`.
        task: the env's :class:`~cable_comanip_env.task.cable_task.CableTask`: the ghost shows
            its reference pose (a moving one at the current time) and the markers its
            equilibrium robot positions; without it, Theorem 1 for the config's target.
        show_forces: draw each cable's force on the load as an arrow (:data:`FORCE_SCALE`).
        ghost_hint: when the target ghost's centre is out of an ``rgb_array`` frame, draw an arrow
            at the frame's edge pointing to it (:func:`edge_hint`, :func:`draw_hint`).
        shadows: let the sun cast shadows (``rgb_array``; off saves about a third of a frame's
            time with software rendering).
        launcher: ``(model, data) -> viewer`` for ``human`` mode (default
            ``mujoco.viewer.launch_passive``); a viewer has ``sync()``, ``is_running()``,
            ``close()``, ``lock()`` and ``cam``.
        clock, sleep: wall-clock seconds and a sleep, for pacing ``human`` mode.

    Raises:
        ValueError: unknown mode or camera, or a frame size that is not an integer in range.
    """

    def __init__(self, physics: Any, mode: str, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT,
                 camera: Optional[str] = None, task: Any = None, show_forces: bool = False, shadows: bool = True,
                 ghost_hint: bool = True,
                 launcher: Optional[Callable[[mujoco.MjModel, mujoco.MjData], Any]] = None,
                 clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep):
        camera = validate_render_options(mode, width, height, camera)
        for name, flag in (("show_forces", show_forces), ("shadows", shadows), ("ghost_hint", ghost_hint)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name}={quote(flag)}; expected True or False")
        self.physics = physics
        self.mode = mode
        self.width, self.height = int(width), int(height)
        self.camera = camera
        self.task = task
        self.show_forces = show_forces
        self.shadows = shadows
        self.ghost_hint = ghost_hint
        model = physics.model
        self.model = model
        #: The state drawn: a copy of the env's, updated before each frame.
        self.data = mujoco.MjData(model)
        body = mujoco.mjtObj.mjOBJ_BODY
        agents = list(physics.agents)
        self._robot_bodies = [mujoco.mj_name2id(model, body, a) for a in agents]
        self._ghost = int(model.body_mocapid[mujoco.mj_name2id(model, body, "target_ghost")])
        self._markers = [int(model.body_mocapid[mujoco.mj_name2id(model, body, f"equilibrium_{a}")])
                         for a in agents]
        self._tendons = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"cable_{a}") for a in agents]
        self._breaking = [float(c.breaking_tension) for c in physics.config.cables]
        self._margin = 2.0 * max(float(r.radius) for r in physics.config.robots)
        self._static_target: Optional[Equilibrium] = None
        self._moving_target: Optional[Tuple[float, Equilibrium]] = None  # (time [s], Theorem 1 there)
        self._free_camera = mujoco.MjvCamera()
        self._free_camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._free_camera.azimuth, self._free_camera.elevation = TRACK_AZIMUTH, TRACK_ELEVATION
        self._renderer: Optional[mujoco.Renderer] = None
        self._launcher = launcher or _launch_passive
        self._viewer: Any = None
        self._clock, self._sleep = clock, sleep
        self._pace_origin: Optional[Tuple[float, float]] = None  # (sim time, wall time)

    # ------------------------------------------------------------------ the frame's content
    def target(self) -> Equilibrium:
        """The equilibrium drawn now (Theorem 1 with the controller's model): at the task's moving
        reference pose at the current time (``reference.pose``), else the task's target, else
        (no task) at the config's target."""
        reference = getattr(self.task, "reference", None)
        if reference is not None and hasattr(reference, "pose"):  # a moving reference
            time = float(self.physics.data.time)
            if self._moving_target is None or self._moving_target[0] != time:
                config = self.physics.config
                position, rotation = reference.pose(time)
                self._moving_target = (time, equilibrium(config, position, rotation, model=config.controller_model()))
            return self._moving_target[1]
        if self.task is not None:
            return self.task.target
        if self._static_target is None:
            config = self.physics.config
            self._static_target = equilibrium(config, model=config.controller_model())
        return self._static_target

    def tensions(self) -> List[float]:
        """Cable tensions [N] of the drawn state (MuJoCo's dead-band spring: k (L - l0) if taut)."""
        model, data = self.model, self.data
        return [float(model.tendon_stiffness[t]) * max(float(data.ten_length[t] - model.tendon_lengthspring[t, 1]), 0.0)
                for t in self._tendons]

    def update(self) -> None:
        """Copy the env's state and update the ghost, markers and cable colours (no drawing)."""
        source, data, model = self.physics.data, self.data, self.model
        data.qpos[:] = source.qpos
        data.qvel[:] = source.qvel
        data.time = source.time
        target = self.target()
        data.mocap_pos[self._ghost] = target.load_position
        quaternion = np.empty(4)
        mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(target.load_rotation, dtype=float).ravel())
        data.mocap_quat[self._ghost] = quaternion
        for marker, position in zip(self._markers, target.robot_positions):
            data.mocap_pos[marker] = position
        mujoco.mj_fwdPosition(model, data)  # kinematics, cameras and tendon paths of the copy
        for tendon, tension, breaking in zip(self._tendons, self.tensions(), self._breaking):
            model.tendon_rgba[tendon] = tension_rgba(tension, breaking)

    def _points(self) -> np.ndarray:
        data = self.data
        return np.vstack([data.xpos[self._robot_bodies], data.site_xpos[self.physics.anchor_sites],
                          data.xpos[self.physics.load_body][None, :]])

    def _camera(self) -> Any:
        if self.camera != "track":
            return self.camera
        lookat, distance = tracking_view(self._points(), self._margin)
        self._free_camera.lookat[:] = lookat
        self._free_camera.distance = distance
        return self._free_camera

    def _add_force_arrows(self, scene: mujoco.MjvScene) -> None:
        data = self.data
        anchors = data.site_xpos[self.physics.anchor_sites]
        robots = data.xpos[self._robot_bodies]
        for anchor, robot, tension in zip(anchors, robots, self.tensions()):
            if tension <= 0.0 or scene.ngeom >= scene.maxgeom:
                continue
            direction = (robot - anchor) / max(float(np.linalg.norm(robot - anchor)), 1e-12)
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.array([0.1, 0.6, 1.0, 1.0], dtype=np.float32))
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, FORCE_ARROW_RADIUS, anchor,
                                 anchor + FORCE_SCALE * tension * direction)
            scene.ngeom += 1

    # ------------------------------------------------------------------ output
    def render(self) -> Optional[np.ndarray]:
        """An RGB frame (height, width, 3) uint8 (``rgb_array``); None for ``human`` (the viewer
        shows the state, paced to real time)."""
        if self.mode == "human":
            self._show()
            return None
        return self.rgb_frame()

    def rgb_frame(self) -> np.ndarray:
        """Draw the current state offscreen: (height, width, 3) uint8, whatever the mode."""
        self.update()
        if self._renderer is None:
            check_gl_usable()  # a fork of a process that rendered would hang in the GL driver
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            mark_gl_used()
        self._renderer.update_scene(self.data, camera=self._camera())
        if not self.shadows:  # in this frame's scene only: the model keeps its lights
            scene = self._renderer.scene
            for light in range(scene.nlight):
                scene.lights[light].castshadow = 0
        if self.show_forces:
            self._add_force_arrows(self._renderer.scene)
        frame = self._renderer.render()
        hint = self.off_frame_hint() if self.ghost_hint else None
        if hint is not None:
            draw_hint(frame, *hint)
        return frame

    def off_frame_hint(self) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """The hint for the last frame drawn (:func:`edge_hint` of the ghost's centre through the
        scene's camera): None if the ghost's centre is in frame or nothing was drawn yet."""
        if self._renderer is None:
            return None
        return edge_hint(*project(self.data.mocap_pos[self._ghost], self.view_camera(), self.width, self.height),
                         self.width, self.height)

    def view_camera(self) -> Any:
        """The OpenGL camera the last frame was drawn with (``mujoco.MjvGLCamera``; a mono frame is
        drawn from the average of the scene's two stereo cameras)."""
        if self._renderer is None:
            raise RuntimeError("no frame has been drawn yet")
        cameras = self._renderer.scene.camera
        return mujoco.mjv_averageCamera(cameras[0], cameras[1])

    def _show(self) -> None:
        if self._viewer is None:
            problem = display_problem()
            if problem is not None and self._launcher is _launch_passive:
                raise RuntimeError(problem)
            self.update()
            try:
                self._viewer = self._launcher(self.model, self.data)
            except Exception as error:  # GLFW failed, or macOS without mjpython
                raise RuntimeError(f"MuJoCo's viewer did not open ({str(error)[:200]}); on macOS run the script "
                                   "with mjpython; headless, use render_mode='rgb_array' with MUJOCO_GL=egl") from None
            self._aim_viewer(initial=True)
        viewer = self._viewer
        if not viewer.is_running():  # the user closed the window: the episode carries on unseen
            return
        with viewer.lock():
            self.update()
            self._aim_viewer(initial=False)
        viewer.sync()
        self._pace(float(self.data.time))

    def _aim_viewer(self, initial: bool) -> None:
        cam = self._viewer.cam
        if self.camera == "track":  # follow the system; the user keeps zoom and angle after the first frame
            lookat, distance = tracking_view(self._points(), self._margin)
            cam.lookat[:] = lookat
            if initial:
                cam.distance, cam.azimuth, cam.elevation = distance, TRACK_AZIMUTH, TRACK_ELEVATION
        elif initial:
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera)

    def _pace(self, sim_time: float) -> None:
        """Sleep so that simulated time advances no faster than wall time (the control rate)."""
        now = self._clock()
        origin = self._pace_origin
        if origin is None or sim_time < origin[0]:  # first frame, or a reset rewound the clock
            self._pace_origin = (sim_time, now)
            return
        ahead = (sim_time - origin[0]) - (now - origin[1])
        if ahead > 0.0:
            self._sleep(ahead)
        elif ahead < -MAX_LAG:  # slower than real time: restart the reference instead of rushing
            self._pace_origin = (sim_time, now)

    def close(self) -> None:
        """Free the GL context and close the viewer window."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def frame_colours(frame: np.ndarray, rgba: Sequence[float], tolerance: float = 60.0) -> float:
    """Fraction of a frame's pixels within `tolerance` (RGB distance, 0-255) of an object's
    colour ``rgba`` (0-1); for checking what a frame shows."""
    colour = 255.0 * np.asarray(rgba[:3], dtype=float)
    return float(np.mean(np.linalg.norm(frame.astype(float) - colour, axis=-1) < tolerance))

"""Videos of episodes: mp4 files (H.264) through imageio and imageio-ffmpeg (the ``video`` extra).

:class:`VideoWriter` streams RGB frames into one mp4, written under a temporary name in the same
folder and renamed to its own only when complete (a run killed midway leaves no truncated file
under the final name). :class:`EpisodeVideos` records every episode of a rollout into its own mp4
through an :class:`~cable_comanip_env.envs.rendering.EnvRenderer` of its own (so the env needs no
render mode). The frame rate is chosen in frames per second of simulated time (default
:data:`DEFAULT_VIDEO_FPS`): every ``k``-th state is drawn (:func:`frame_step`: ``k = round(control
rate / fps)``, at least 1) and the video plays at ``control rate / k``, in real time. An episode of
``n`` steps has the states ``0, k, 2k, ...`` and always the final one: ``ceil(n / k) + 1`` frames
(``fps`` at the control rate: **steps + 1**).

    >>> from cable_comanip_env.tools.video import write_video
    >>> write_video("episode.mp4", frames, fps=50)  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, List, Optional, Sequence, Union

import numpy as np

from cable_comanip_env.envs.rendering import DEFAULT_HEIGHT, DEFAULT_WIDTH, EnvRenderer
from cable_comanip_env.sim.scene import MAX_FRAME_HEIGHT, MAX_FRAME_WIDTH

#: What to install when imageio or its ffmpeg binary is missing.
VIDEO_HINT = ("writing videos needs imageio and imageio-ffmpeg: pip install 'cable-comanip-env[video]' "
              "(or pip install imageio imageio-ffmpeg)")


#: Frames per second of simulated time of the videos when none is asked for: every 2nd state at the
#: default 50 Hz control rate, half the frames (and half the rendering time) of every state.
DEFAULT_VIDEO_FPS = 25.0
#: Largest frame rate asked for (a rate above the control rate draws every state).
MAX_VIDEO_FPS = 1000.0
#: Smallest frame side [pixels] (the renderer's).
MIN_VIDEO_SIDE = 16


def check_video_settings(fps: Any, width: Any, height: Any, *, prefix: str = "video_") -> None:
    """Refuse video settings before anything is rendered (one check for every command and API).

    Args:
        fps: frames per second of simulated time: a finite number in (0, :data:`MAX_VIDEO_FPS`].
        width, height: frame size [pixels]: whole numbers from :data:`MIN_VIDEO_SIDE` up to
            :data:`~cable_comanip_env.sim.scene.MAX_FRAME_WIDTH` x
            :data:`~cable_comanip_env.sim.scene.MAX_FRAME_HEIGHT`, and even (H.264's yuv420p;
            an odd side would be resized silently).
        prefix: how the settings are named in messages: ``video_`` (``video_fps=0``), ``--video-``
            (``--video-fps 0``).

    Raises:
        ValueError: naming the setting and its value.
    """
    separator = " " if prefix.startswith("--") else "="
    name = f"{prefix}fps"
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps):
        raise ValueError(f"{name}{separator}{str(fps)[:20]}: expected a finite number of frames per second")
    if not 0 < fps <= MAX_VIDEO_FPS:
        raise ValueError(f"{name}{separator}{fps:g} must be in (0, {MAX_VIDEO_FPS:g}] frames per second")
    for side, value, largest in (("width", width, MAX_FRAME_WIDTH), ("height", height, MAX_FRAME_HEIGHT)):
        name = f"{prefix}{side}"
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name}{separator}{str(value)[:20]}: expected a whole number of pixels")
        if not MIN_VIDEO_SIDE <= value <= largest:
            raise ValueError(f"{name}{separator}{value} must be in {MIN_VIDEO_SIDE}..{largest} pixels")
        if value % 2:
            raise ValueError(f"{name}{separator}{value} must be even (H.264 video)")


def frame_step(control_rate: float, fps: Optional[float]) -> int:
    """Draw every this many steps for about `fps` frames per second of simulated time at
    `control_rate` [Hz] (None: every step); at least 1."""
    if fps is None:
        return 1
    return max(1, int(round(control_rate / fps)))


def describe_rate(control_rate: float, fps: Optional[float], width: int, height: int) -> str:
    """What a video's frames are, for the command line: ``25 frames/s (every 2nd step of 50 Hz), 640 x 480``."""
    step = frame_step(control_rate, fps)
    nth = "every step" if step == 1 else f"every {step}{_ordinal_suffix(step)} step"
    return f"{control_rate / step:g} frames/s ({nth} of {control_rate:g} Hz), {width} x {height}"


def _ordinal_suffix(number: int) -> str:
    if 10 <= number % 100 <= 20:
        return "th"
    return {1: "st", 2: "nd", 3: "rd"}.get(number % 10, "th")


def require_video() -> Any:
    """``imageio.v2`` with an ffmpeg binary, or an ImportError saying what to install."""
    try:
        # optional dependencies (the ``video`` extra)
        import imageio.v2 as imageio
        import imageio_ffmpeg
    except ImportError as error:
        raise ImportError(f"{VIDEO_HINT} ({error})") from None
    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError as error:  # the package is there but its binary is not
        raise ImportError(f"{VIDEO_HINT} ({str(error)[:200]})") from None
    return imageio


class VideoWriter:
    """One mp4 file, written frame by frame (nothing is held in memory).

    The frames go to a hidden temporary file in the same folder (``.<name>.<random>.partial.mp4``),
    renamed to `path` by :meth:`close` once the file is complete; :meth:`abort` (or leaving a
    ``with`` block by an exception) deletes it. So `path` is never a truncated video: it is the
    old file (if any) or the complete new one. A process killed outright leaves the hidden file.

    Args:
        path: the ``.mp4`` file to write (its directory must exist).
        fps: frames per second (> 0).

    Raises:
        ValueError: a path not ending in ``.mp4``, a missing directory or a bad fps.
        ImportError: imageio / imageio-ffmpeg are not installed (:data:`VIDEO_HINT`).
    """

    def __init__(self, path: Union[str, Path], fps: float):
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ValueError(f"video path {str(path)[-60:]!r}: expected a .mp4 file")
        if not path.parent.is_dir():
            raise ValueError(f"video directory {str(path.parent)[-60:]!r} does not exist")
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps={str(fps)[:20]}; expected a positive number of frames per second")
        imageio = require_video()
        self.path = path
        self.fps = float(fps)
        self.frames = 0
        handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".partial.mp4", dir=path.parent)
        os.close(handle)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's file is private (0600); a video is not
        #: Where the frames are written until :meth:`close` renames it to :attr:`path`.
        self.temporary_path = Path(temporary)
        try:
            # macro_block_size=2: H.264 (yuv420p) needs even sides only; no silent resizing to 16s.
            self._writer: Any = imageio.get_writer(str(self.temporary_path), fps=self.fps, codec="libx264",
                                                   quality=7, macro_block_size=2, pixelformat="yuv420p")
        except BaseException:
            self.temporary_path.unlink(missing_ok=True)
            raise

    def append(self, frame: np.ndarray) -> None:
        """Add one RGB frame, (H, W, 3) uint8, the same size as the first."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"frame of shape {frame.shape} and dtype {frame.dtype}; expected (H, W, 3) uint8")
        if self._writer is None:
            raise ValueError(f"{self.path.name} is closed")
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> int:
        """Finish the file and give it its name (atomically); returns the number of frames written."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
                os.replace(self.temporary_path, self.path)
            except BaseException:
                self.temporary_path.unlink(missing_ok=True)
                raise
        return self.frames

    def abort(self) -> None:
        """Stop writing and delete the unfinished file (`path` is left as it was)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            try:
                writer.close()
            finally:
                self.temporary_path.unlink(missing_ok=True)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, kind: Any, *exc: Any) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


def write_video(path: Union[str, Path], frames: Iterable[np.ndarray], fps: float) -> int:
    """Write `frames` (RGB uint8) to the mp4 `path` at `fps`; returns the frame count."""
    with VideoWriter(path, fps) as writer:
        for frame in frames:
            writer.append(frame)
        return writer.frames


def read_video_frames(path: Union[str, Path]) -> List[np.ndarray]:
    """Decode every frame of a video (for checks; needs the ``video`` extra)."""
    imageio = require_video()
    reader = imageio.get_reader(str(path))
    try:
        return [np.asarray(frame) for frame in reader]
    finally:
        reader.close()


def _umask() -> int:
    """The process's file mode creation mask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name)


class EpisodeVideos:
    """Records each episode of a rollout of one env into ``<directory>/<prefix>_<name>.mp4``.

    Use :meth:`policy_factory` in place of the policy factory and call :meth:`end_episode`
    when an episode ends (before the next reset); the ``k``-th episode is called ``names[k]``.
    An episode that has not ended when :meth:`close` is called (an interrupted run) is discarded.

    Args:
        env: the parallel env (or a wrapper of it).
        directory: an existing directory.
        prefix: the file names' start (e.g. ``tL+1.5``).
        names: one name per episode, in order (e.g. ``seed0``, ``near``).
        width, height, camera: as for :class:`~cable_comanip_env.envs.rendering.EnvRenderer`.
        fps: frames per second of simulated time (see the module docstring; None: every state).

    Raises:
        ValueError: bad settings (:func:`check_video_settings`).
        ImportError: imageio / imageio-ffmpeg are not installed.
    """

    def __init__(self, env: Any, directory: Union[str, Path], prefix: str, names: Sequence[str],
                 width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, camera: Optional[str] = None,
                 fps: Optional[float] = DEFAULT_VIDEO_FPS):
        core = getattr(env, "unwrapped", env)
        control_rate = float(core.metadata["render_fps"])
        check_video_settings(control_rate if fps is None else fps, width, height)
        require_video()
        self.directory = Path(directory)
        self.prefix, self.names = prefix, list(names)
        #: Every this many steps a frame is drawn.
        self.step = frame_step(control_rate, fps)
        #: The videos' frame rate: the control rate over :attr:`step` (real time).
        self.fps = control_rate / self.step
        self._calls = 0  # policy calls in the open episode
        self.renderer = EnvRenderer(core.physics, "rgb_array", width=width, height=height, camera=camera,
                                    task=core.task)
        #: The files written so far, with their frame counts.
        self.written: List[tuple] = []
        self._writer: Optional[VideoWriter] = None

    def policy_factory(self, factory: Callable[[Any], Callable]) -> Callable[[Any], Callable]:
        """`factory` with every policy call preceded by a frame of the state it sees."""
        def recording_factory(env: Any) -> Callable:
            policy = factory(env)
            index = len(self.written)
            name = self.names[index] if index < len(self.names) else f"episode{index}"
            if self._writer is not None:  # an episode that never ended
                self._writer.abort()
            self._writer = VideoWriter(self.directory / _safe(f"{self.prefix}_{name}.mp4"), self.fps)
            self._calls = 0

            def recording_policy(observations: Any) -> Any:
                if self._calls % self.step == 0:
                    self.frame()
                self._calls += 1
                return policy(observations)
            return recording_policy
        return recording_factory

    def frame(self) -> None:
        """Append a frame of the env's current state to the open episode's video."""
        if self._writer is not None:
            self._writer.append(self.renderer.rgb_frame())

    def end_episode(self) -> None:
        """Add the final state's frame (always, also off the :attr:`step` cadence) and finish the
        episode's file."""
        if self._writer is None:
            return
        self.frame()
        self.written.append((self._writer.path, self._writer.close()))
        self._writer = None

    def close(self) -> None:
        """Discard an unfinished episode's file (nothing under its name) and free the renderer."""
        try:
            if self._writer is not None:
                self._writer.abort()
                self._writer = None
        finally:
            self.renderer.close()

"""Videos of episodes: mp4 files (H.264) through imageio and imageio-ffmpeg (the ``video`` extra).

:class:`VideoWriter` streams RGB frames into one mp4; :class:`EpisodeVideos` records every
episode of a rollout into its own mp4 through an :class:`~cable_comanip_env.envs.rendering.EnvRenderer`
of its own (so the env needs no render mode): one frame of the state each policy call sees (the
reset state and the state after every step but the last) and one of the final state when the
episode ends, i.e. **steps + 1 frames** per episode, at the env's control rate
(``render_fps = 1 / dt``, real time).

    >>> from cable_comanip_env.tools.video import write_video
    >>> write_video("episode.mp4", frames, fps=50)  # doctest: +SKIP
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Callable, Iterable, List, Optional, Sequence, Union

import numpy as np

from cable_comanip_env.envs.rendering import DEFAULT_HEIGHT, DEFAULT_WIDTH, EnvRenderer

#: What to install when imageio or its ffmpeg binary is missing.
VIDEO_HINT = ("writing videos needs imageio and imageio-ffmpeg: pip install 'cable-comanip-env[video]' "
              "(or pip install imageio imageio-ffmpeg)")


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
        # macro_block_size=2: H.264 (yuv420p) needs even sides only; no silent resizing to 16s.
        self._writer: Any = imageio.get_writer(str(path), fps=self.fps, codec="libx264", quality=7,
                                               macro_block_size=2, pixelformat="yuv420p")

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
        """Finish the file; returns the number of frames written."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        return self.frames

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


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


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name)


class EpisodeVideos:
    """Records each episode of a rollout of one env into ``<directory>/<prefix>_<name>.mp4``.

    Use :meth:`policy_factory` in place of the policy factory and call :meth:`end_episode`
    when an episode ends (before the next reset); the ``k``-th episode is called ``names[k]``.

    Args:
        env: the parallel env (or a wrapper of it).
        directory: an existing directory.
        prefix: the file names' start (e.g. ``tL+1.5``).
        names: one name per episode, in order (e.g. ``seed0``, ``near``).
        width, height, camera: as for :class:`~cable_comanip_env.envs.rendering.EnvRenderer`.
    """

    def __init__(self, env: Any, directory: Union[str, Path], prefix: str, names: Sequence[str],
                 width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, camera: Optional[str] = None):
        require_video()
        core = getattr(env, "unwrapped", env)
        self.directory = Path(directory)
        self.prefix, self.names = prefix, list(names)
        self.fps = float(core.metadata["render_fps"])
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
            self._writer = VideoWriter(self.directory / _safe(f"{self.prefix}_{name}.mp4"), self.fps)

            def recording_policy(observations: Any) -> Any:
                self.frame()
                return policy(observations)
            return recording_policy
        return recording_factory

    def frame(self) -> None:
        """Append a frame of the env's current state to the open episode's video."""
        if self._writer is not None:
            self._writer.append(self.renderer.rgb_frame())

    def end_episode(self) -> None:
        """Add the final state's frame and finish the episode's file."""
        if self._writer is None:
            return
        self.frame()
        self.written.append((self._writer.path, self._writer.close()))
        self._writer = None

    def close(self) -> None:
        """Finish an unfinished file and free the renderer."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self.renderer.close()

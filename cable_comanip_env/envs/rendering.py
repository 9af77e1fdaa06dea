"""Rendering of the env: RGB frames (``render_mode="rgb_array"``) and MuJoCo's viewer (``"human"``).

MuJoCo renders offscreen through OpenGL: on a machine without a display set ``MUJOCO_GL=egl``
(or ``osmesa``) before importing mujoco.
"""

from __future__ import annotations

from typing import Any, Optional

import mujoco
import numpy as np

#: Frame size of ``rgb_array`` frames [pixels].
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480


class EnvRenderer:
    """Renders one env's physics; created on the first ``render()`` call.

    Args:
        physics: the env's :class:`~cable_comanip_env.sim.physics.CablePhysics`.
        mode: ``"rgb_array"`` or ``"human"``.
    """

    def __init__(self, physics: Any, mode: str):
        self.physics = physics
        self.mode = mode
        self._renderer: Optional[mujoco.Renderer] = None

    def render(self) -> Optional[np.ndarray]:
        """An RGB frame (H, W, 3) uint8 (``rgb_array``); None for ``human``."""
        if self.mode == "human":
            raise RuntimeError("render_mode='human' needs MuJoCo's interactive viewer and a display; "
                               "on a headless machine use render_mode='rgb_array' with MUJOCO_GL=egl")
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, DEFAULT_HEIGHT, DEFAULT_WIDTH)
        self._renderer.update_scene(self.physics.data, camera="overview")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

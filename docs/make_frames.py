"""Make docs/frames.png: the admittance baseline at t_L = +1.5 N converging, at t_L = -1 N flipping.

Both rows start from the same random start (``reset(seed=0)``, the evaluation's seed 0) and are
drawn by the tracking camera at the same instants. The translucent green beam is the target
(the ghost), the faint spheres the robots' equilibrium positions; cables go from grey (slack)
through amber to red (breaking). With t_L > 0 the beam settles on its ghost; with t_L < 0 it
turns round towards the mirrored configuration Q- (Theorem 3 of Tognon et al., RA-L 2018).

Run from the repository root (needs the eval extra for matplotlib; headless: MUJOCO_GL=egl)::

    MUJOCO_GL=egl python docs/make_frames.py            # writes docs/frames.png
    MUJOCO_GL=egl python docs/make_frames.py out.png --times 0 5 10 20 40
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Dict, List, Sequence

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from cable_comanip_env.analysis.rollout import admittance_policy_factory  # noqa: E402
from cable_comanip_env.envs.parallel import CableComanipEnv  # noqa: E402
from cable_comanip_env.envs.rendering import EnvRenderer  # noqa: E402
from cable_comanip_env.tools.formatting import force_text  # noqa: E402

#: Instants of the strip [s] and the frames' size [pixels].
TIMES = (0.0, 2.0, 5.0, 10.0, 40.0)
WIDTH, HEIGHT = 320, 240
FORCES = (1.5, -1.0)
SEED = 0


def episode_frames(internal_force: float, times: Sequence[float], scenario: str = "paper_regulation",
                   camera: str = "track", seed: int = SEED) -> Dict[str, List]:
    """Frames of one baseline episode at `times` [s], with the position/attitude errors there."""
    env = CableComanipEnv(scenario, internal_force=internal_force, task__time_limit=max(times) + 1.0)
    renderer = EnvRenderer(env.physics, "rgb_array", width=WIDTH, height=HEIGHT, camera=camera, task=env.task)
    try:
        observations, infos = env.reset(seed=seed)
        policy = admittance_policy_factory(env)
        out: Dict[str, List] = {"frames": [], "errors": []}
        step = 0
        for t in times:
            target_step = int(round(t / env.dt))
            while step < target_step and env.agents:
                observations, _, _, _, infos = env.step(policy(observations))
                step += 1
            info = infos[env.possible_agents[0]]
            out["frames"].append(renderer.rgb_frame())
            out["errors"].append((float(info["load_position_error"]), float(info["load_attitude_error"])))
        return out
    finally:
        renderer.close()
        env.close()


def make_strip(path: Path, times: Sequence[float] = TIMES) -> Path:
    """Render both rows and save the strip (PNG) to `path`."""
    import matplotlib  # optional dependency (the eval extra)

    matplotlib.use("Agg")
    from matplotlib import pyplot

    rows = [(force, episode_frames(force, times)) for force in FORCES]
    figure, axes = pyplot.subplots(len(rows), len(times), figsize=(1.9 * len(times), 1.65 * len(rows)),
                                   squeeze=False)
    for r, (force, row) in enumerate(rows):
        for c, (frame, (position_error, attitude_error)) in enumerate(zip(row["frames"], row["errors"])):
            axis = axes[r][c]
            axis.imshow(frame)
            axis.set_xticks([])
            axis.set_yticks([])
            axis.set_xlabel(f"t = {times[c]:g} s: {position_error:.2f} m, {math.degrees(attitude_error):.0f} deg",
                            fontsize=6.5)
            if c == 0:
                axis.set_ylabel(f"t_L = {force_text(force)} N", fontsize=8)
    figure.suptitle(f"admittance baseline, start seed {SEED} (green: the target; "
                    "position and attitude errors under each frame)", fontsize=8)
    figure.tight_layout(pad=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    pyplot.close(figure)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", nargs="?", default=str(Path(__file__).with_name("frames.png")))
    parser.add_argument("--times", nargs="+", type=float, default=list(TIMES), help="instants [s]")
    args = parser.parse_args()
    times = [float(t) for t in args.times]
    if not times or any(not np.isfinite(t) or t < 0 for t in times):
        parser.error("--times: non-negative seconds")
    print(make_strip(Path(args.path), times))


if __name__ == "__main__":
    main()

"""Record the golden trajectories of the rotor-level quadrotor.

Run from the repository root, on the commit whose behaviour is the reference:

    python tests/golden/record_rotors.py

It writes ``tests/golden/rotors.npz``: the cases of :data:`CASES` on the parallel env (the
quadrotor cases of ``record_features.py`` with the default ``paper`` airframe, whose rotors
saturate in them, and a hummingbird case with motors and drag), recorded as ``record_features.py``
records (``record_case``). ``tests/test_golden.py`` replays them.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location("golden_record_features", Path(__file__).with_name("record_features.py"))
assert _spec is not None and _spec.loader is not None
FEATURES = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(FEATURES)

HUMMINGBIRDS = {"robots": {agent: {"airframe": "hummingbird"} for agent in ("master", "slave")}}
# name, scenario, overrides, policy ("baseline" or "random:<scale>"), seed, steps
CASES = (
    ("rotors_tension_s0", "paper_regulation", {"internal_force": 1.5, "robot_model": "quadrotor"}, "baseline", 0, 300),
    ("rotors_random_s1", "paper_regulation", {"internal_force": 1.0, "robot_model": "quadrotor"}, "random:0.3", 1, 200),
    ("rotors_hummingbird_s2", "paper_regulation", {"internal_force": 1.5, "robot_model": "quadrotor", **HUMMINGBIRDS},
     "random:0.2", 2, 200),
)


def main() -> None:
    arrays = {}
    for name, scenario, overrides, policy_name, seed, steps in CASES:
        for key, value in FEATURES.record_case(scenario, overrides, policy_name, seed, steps).items():
            arrays[f"{name}/{key}"] = value
    FEATURES.save("rotors.npz", arrays)


if __name__ == "__main__":
    main()

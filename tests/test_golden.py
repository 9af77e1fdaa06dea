"""The refactored core reproduces the golden trajectories of the pre-refactor core to 1e-9.

``tests/golden/trajectories.npz`` was recorded by ``tests/golden/record.py`` at the commit it
names (the last commit before the layered core); this test drives today's env through the same
cases with the same recorder and compares every stored quantity: observations, rewards, the
numeric infos, ``state()`` and the float64 physics read-outs, every 5th step; once on the compiled
step kernel (where the configuration allows it) and once on the Python path.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from cable_comanip_env.task.step_kernel import PURE_PYTHON_VARIABLE

GOLDEN = Path(__file__).parent / "golden"
TOLERANCE = 1e-9  # absolute, on every stored number (m, m/s, N, J, rad, reward units)


def _recorder():
    spec = importlib.util.spec_from_file_location("golden_record", GOLDEN / "record.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


RECORDER = _recorder()
STORED = np.load(GOLDEN / "trajectories.npz")


@pytest.mark.parametrize("path", ["kernel", "python"])
@pytest.mark.parametrize("case", RECORDER.CASES, ids=[c[0] for c in RECORDER.CASES])
def test_reproduces_golden_trajectory(case, path, monkeypatch):
    if path == "python":
        monkeypatch.setenv(PURE_PYTHON_VARIABLE, "1")
    name, scenario, overrides, policy, seed, steps = case
    replayed = RECORDER.record_case(scenario, overrides, policy, seed, steps)
    stored_keys = sorted(k.split("/", 1)[1] for k in STORED.files if k.startswith(f"{name}/"))
    assert sorted(replayed) == stored_keys
    for key in stored_keys:
        expected = STORED[f"{name}/{key}"]
        actual = replayed[key]
        assert actual.shape == expected.shape, f"{name}/{key}: {actual.shape} != {expected.shape} (episode length?)"
        np.testing.assert_allclose(actual, expected, rtol=0.0, atol=TOLERANCE, err_msg=f"{name}/{key}")


def test_golden_file_names_its_commit():
    assert len(str(STORED["recorded_at_commit"])) == 40

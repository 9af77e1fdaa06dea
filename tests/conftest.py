"""Shared fixtures. Tests run against the source tree or the installed package alike."""

import os

# Offscreen rendering needs the GL backend chosen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import cable_comanip_env  # noqa: E402


@pytest.fixture
def env():
    environment = cable_comanip_env.parallel_env()
    yield environment
    environment.close()


def zero_actions():
    return {agent: np.zeros(3, dtype=np.float32) for agent in cable_comanip_env.AGENTS}

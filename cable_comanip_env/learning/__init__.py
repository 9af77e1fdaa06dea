"""Learning with Stable-Baselines3: hyperparameters, training, trained policies, the shared learner.

Needs the ``train`` extra (``pip install "cable-comanip-env[train]"``; for a CPU-only torch
install ``torch`` from PyTorch's CPU index first, see the README). The env package itself
never imports this subpackage. Only this ``__init__``, :mod:`.algorithms` and :mod:`.hyperparams`
import without Stable-Baselines3 and torch (the CLI builds its ``train`` options from them);
every other module needs both.

Run directories hold data only (no pickles): see :mod:`.run_format` and ``docs/run_format.md``.
"""

from __future__ import annotations

import importlib.util

TRAIN_HINT = ('stable-baselines3 is not installed; install the learning extra: pip install "cable-comanip-env[train]" '
              '(from a source checkout: pip install -e ".[train]"); for a CPU-only torch first run '
              '"pip install torch --index-url https://download.pytorch.org/whl/cpu"')


def require_sb3() -> None:
    """Raise ImportError with :data:`TRAIN_HINT` if Stable-Baselines3 is missing."""
    if importlib.util.find_spec("stable_baselines3") is None:
        raise ImportError(TRAIN_HINT)

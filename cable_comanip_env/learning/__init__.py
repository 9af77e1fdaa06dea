"""Learning with Stable-Baselines3: hyperparameters, training, trained policies, the shared learner.

Needs the ``train`` extra (``pip install "cable-comanip-env[train]"``; for a CPU-only torch
install ``torch`` from PyTorch's CPU index first, see the README). The env package itself
never imports this subpackage.
"""

from __future__ import annotations

TRAIN_HINT = ('stable-baselines3 is not installed; install the learning extra: pip install "cable-comanip-env[train]" '
              '(from a source checkout: pip install -e ".[train]"); for a CPU-only torch first run '
              '"pip install torch --index-url https://download.pytorch.org/whl/cpu"')


def require_sb3() -> None:
    """Raise ImportError with :data:`TRAIN_HINT` if Stable-Baselines3 is missing."""
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        raise ImportError(TRAIN_HINT)

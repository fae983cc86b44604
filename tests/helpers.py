"""Helpers shared by the tests (importable as ``helpers``: tests/ is on sys.path under pytest)."""

import numpy as np

from syncobs import ModulatedExcitation

H_PAPER = 5e-5
"""20 kHz, the paper's sampling rate."""


def excitation_record(duration: float, h: float = H_PAPER, seed: int = 1) -> np.ndarray:
    """The §5 excitation sampled at t_k = k h, shape (N,)."""
    n = int(round(duration / h)) + 1
    return ModulatedExcitation(duration, seed=seed).force(np.arange(n) * h)

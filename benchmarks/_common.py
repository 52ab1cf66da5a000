"""Workloads shared by the benchmark scripts."""

from __future__ import annotations

import math

import numpy as np

from ddff import ModalPlant


def moves(n_samples: int, dt: float) -> np.ndarray:
    """u_mff of back-and-forth moves (0.5, 1, 2 mrad in 24-36 samples), one per 1000 samples.

    Acceleration ``A sin(2 pi t / T)`` over the T samples of each move.
    """
    gain = ModalPlant().gain
    u = np.zeros(n_samples)
    plan = [(0.5e-3, 24), (1.0e-3, 32), (2.0e-3, 36)]
    start, sign, i = 0, 1.0, 0
    while start + plan[i % 3][1] <= n_samples:
        stroke, n_move = plan[i % 3]
        t = np.arange(n_move) * dt
        t_move = n_move * dt
        acc = 2 * math.pi * stroke / t_move**2 * np.sin(2 * math.pi * t / t_move)
        u[start : start + n_move] = sign * acc / gain
        start, sign, i = start + 1000, -sign, i + 1
    return u

"""The fixed-step integrator the closed-loop simulations share."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def rk4_step(derivative: Callable[[np.ndarray, np.ndarray, Any], np.ndarray], x, u, state, h: float) -> np.ndarray:
    """One classical RK4 step of ``ẋ = derivative(x, u, state)`` with ``u`` and ``state`` held.

    ``x`` is ``[q (10), z (9), …]``; the base quaternion is renormalized after
    the step (RK4 keeps it unit only to its truncation error).
    """
    k1 = derivative(x, u, state)
    k2 = derivative(x + 0.5 * h * k1, u, state)
    k3 = derivative(x + 0.5 * h * k2, u, state)
    k4 = derivative(x + h * k3, u, state)
    out = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    out[3:7] /= np.linalg.norm(out[3:7])
    return out

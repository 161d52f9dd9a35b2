"""Angle helpers (rad)."""
import numpy as np


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi) rad.  Scalars or arrays; numba compiles it unchanged."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi

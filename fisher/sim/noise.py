"""Counter-based Gaussian noise.

A draw is a pure function of (episode key, counter), so an episode sees the
same noise whether it runs alone or as one row of a batch of any size, and no
per-episode generator object has to be stepped in a Python loop.  The hash is
SplitMix64 (Steele, Lea and Flood 2014); two hashes feed a Box-Muller draw.
"""
from __future__ import annotations

import math

import numba
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


@numba.njit(cache=True, inline="always")
def splitmix64(z):
    """One SplitMix64 output for the uint64 input ``z`` (wrapping arithmetic)."""
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@numba.njit(cache=True)
def normal_pair(key, counter):
    """Two independent standard normal draws for (uint64 key, int counter)."""
    base = splitmix64(key ^ (np.uint64(counter) * _GOLDEN))
    h1 = splitmix64(base)
    h2 = splitmix64(base ^ _M1)
    u1 = ((h1 >> _S11) + np.uint64(1)) * _INV53  # in (0, 1]
    u2 = (h2 >> _S11) * _INV53
    rad = math.sqrt(-2.0 * math.log(u1))
    ang = 2.0 * math.pi * u2
    return rad * math.cos(ang), rad * math.sin(ang)


def episode_key(seed: int) -> np.uint64:
    """Noise key of an episode from its integer seed (any int >= 0)."""
    return splitmix64(np.uint64(seed & 0xFFFFFFFFFFFFFFFF) * np.uint64(2) + np.uint64(1))

"""Swarm consistency of Section III-C: the SNR-weighted Laplacian and its
algebraic connectivity (second-smallest eigenvalue)."""
from __future__ import annotations

import math

import numba
import numpy as np

from fisher.sim.sonar import SonarParams, pairwise_snr_db


def snr_laplacian(positions_xy, sonar: SonarParams = SonarParams()) -> np.ndarray:
    """Laplacian L (..., N, N) of AUVs at ``positions_xy`` (..., N, 2) in metres.

    l_ij = -a_ij where the pairwise SNR a_ij >= DT, else 0; l_ii = sum of the kept a_ik.
    """
    p = np.asarray(positions_xy, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 2:
        raise ValueError(f"positions_xy must have shape (..., N, 2); got {p.shape}")
    d = np.linalg.norm(p[..., :, None, :] - p[..., None, :, :], axis=-1)
    a = pairwise_snr_db(d, sonar)
    n = p.shape[-2]
    keep = (a >= sonar.detection_threshold_db) & ~np.eye(n, dtype=bool)
    w = np.where(keep, a, 0.0)
    lap = -w
    idx = np.arange(n)
    lap[..., idx, idx] = w.sum(axis=-1)
    return lap


def algebraic_connectivity(positions_xy, sonar: SonarParams = SonarParams()):
    """Algebraic connectivity lambda (second-smallest Laplacian eigenvalue).

    positions_xy: (N, 2) array in metres, N >= 2, or a stack (..., N, 2), which
    gives an array of shape (...).  Two AUVs 14.02 m apart give lambda = 100.1.
    """
    p = np.asarray(positions_xy, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 2 or p.shape[-2] < 2:
        raise ValueError(f"positions_xy must have shape (N, 2) with N >= 2; got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions_xy must be finite")
    eig = np.linalg.eigvalsh(snr_laplacian(p, sonar))
    lam = eig[..., 1]
    return float(lam) if lam.ndim == 0 else lam


@numba.njit(cache=True, inline="always")
def _helmert(i, k):
    """Entry (i, k) of the orthonormal Helmert basis of the complement of the ones vector."""
    c = 1.0 / math.sqrt((k + 1.0) * (k + 2.0))
    if i <= k:
        return c
    if i == k + 1:
        return -(k + 1.0) * c
    return 0.0


@numba.njit(cache=True)
def lambda2_of_laplacian(lap):
    """Second-smallest eigenvalue of a graph Laplacian ``lap`` (N, N), N >= 2.

    The all-ones vector is always an eigenvector with eigenvalue 0, so lambda_2
    is the smallest eigenvalue of L projected onto its orthogonal complement
    (Helmert basis).  For N <= 4 that (N-1)-square matrix has a closed-form
    spectrum, which keeps the simulator's per-step cost flat; larger swarms use
    LAPACK.  Equals ``np.linalg.eigvalsh(lap)[1]`` (tested).
    """
    n = lap.shape[0]
    m = n - 1
    if m > 3:
        return np.linalg.eigvalsh(lap)[1]
    # p = Q^T L Q by explicit sums: small fixed sizes, no allocation or BLAS call.
    p = np.empty((3, 3))
    for k in range(m):
        for l in range(k, m):  # noqa: E741 (the textbook's index names)
            acc = 0.0
            for i in range(k + 2):
                for j in range(l + 2):
                    acc += _helmert(i, k) * lap[i, j] * _helmert(j, l)
            p[k, l] = acc
            p[l, k] = acc
    if m == 1:
        return p[0, 0]
    if m == 2:
        a, b, d = p[0, 0], p[0, 1], p[1, 1]
        return 0.5 * (a + d - math.sqrt((a - d) * (a - d) + 4.0 * b * b))
    if m == 3:
        off = p[0, 1] ** 2 + p[0, 2] ** 2 + p[1, 2] ** 2
        if off == 0.0:
            return min(p[0, 0], min(p[1, 1], p[2, 2]))
        tr3 = (p[0, 0] + p[1, 1] + p[2, 2]) / 3.0
        s = math.sqrt(((p[0, 0] - tr3) ** 2 + (p[1, 1] - tr3) ** 2 + (p[2, 2] - tr3) ** 2 + 2.0 * off) / 6.0)
        b00, b11, b22 = (p[0, 0] - tr3) / s, (p[1, 1] - tr3) / s, (p[2, 2] - tr3) / s
        b01, b02, b12 = p[0, 1] / s, p[0, 2] / s, p[1, 2] / s
        det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
        r = min(max(0.5 * det, -1.0), 1.0)
        phi = math.acos(r) / 3.0
        return tr3 + 2.0 * s * math.cos(phi + 2.0 * math.pi / 3.0)

"""Swarm consistency of Section III-C: the SNR-weighted Laplacian and its
algebraic connectivity (second-smallest eigenvalue)."""
from __future__ import annotations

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

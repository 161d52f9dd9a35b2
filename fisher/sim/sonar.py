"""Underwater acoustics of Section III-B: Thorp absorption, transmission loss,
the active and passive sonar equations, detection range and pairwise SNR.

Every quantity is in dB except distances (m) and frequency (kHz).  The formula
functions use only numpy ufuncs, so they accept scalars or arrays and numba can
compile them for the simulator kernel unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fisher import table1


@dataclass(frozen=True)
class SonarParams:
    """Sonar parameters of Table I (dB) and the centre frequency (kHz).

    The PDF's Table I prints the frequency as "1.0 rad/s"; the seed text and
    SPEC.md settle it as 10 kHz.
    """

    source_level_db: float = table1.SOURCE_LEVEL_DB  # SL
    target_strength_db: float = table1.TARGET_STRENGTH_DB  # TS
    directivity_index_db: float = table1.DIRECTIVITY_INDEX_DB  # DI
    detection_threshold_db: float = table1.DETECTION_THRESHOLD_DB  # DT
    noise_level_db: float = table1.NOISE_LEVEL_DB  # NL
    frequency_khz: float = table1.FREQUENCY_KHZ  # f


def thorp_alpha_db_per_km(frequency_khz):
    """Thorp's absorption coefficient alpha(f) in dB/km, f in kHz."""
    f2 = frequency_khz * frequency_khz
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


def transmission_loss_db(distance_m, alpha_db_per_km):
    """One-way transmission loss TL = 20 lg d + d alpha 1e-3 (dB), d in m.

    Distances are floored at 1 cm so that a zero distance gives a finite loss.
    """
    d = np.maximum(distance_m, 1e-2)
    return 20.0 * np.log10(d) + d * alpha_db_per_km * 1e-3


def active_margin_db(tl_db, sl, ts, nl, di, dt):
    """Active sonar echo margin EM = SL - 2 TL + TS - (NL - DI) - DT (dB)."""
    return sl - 2.0 * tl_db + ts - (nl - di) - dt


def passive_margin_db(tl_db, sl, nl, di, dt):
    """Passive sonar margin EM = SL - TL - NL + DI - DT (dB)."""
    return sl - tl_db - nl + di - dt


def snr_db(tl_db, sl, nl, di):
    """Pairwise communication SNR a_ij = SL - TL - NL + DI (dB)."""
    return sl - tl_db - nl + di


def echo_margin_db(distance_m, sonar: SonarParams = SonarParams()):
    """Active echo margin (dB) of a reflector at ``distance_m`` (m, scalar or array)."""
    s = sonar
    tl = transmission_loss_db(distance_m, thorp_alpha_db_per_km(s.frequency_khz))
    return active_margin_db(tl, s.source_level_db, s.target_strength_db, s.noise_level_db,
                            s.directivity_index_db, s.detection_threshold_db)


def pairwise_snr_db(distance_m, sonar: SonarParams = SonarParams()):
    """Communication SNR a_ij (dB) between two AUVs ``distance_m`` apart (m)."""
    s = sonar
    tl = transmission_loss_db(distance_m, thorp_alpha_db_per_km(s.frequency_khz))
    return snr_db(tl, s.source_level_db, s.noise_level_db, s.directivity_index_db)


def _zero_crossing(fn, hi_m: float = 1e6) -> float:
    # Both margins fall monotonically with distance, so the root is unique.
    return float(brentq(fn, 1e-2, hi_m, xtol=1e-10))


def detection_radius(sonar: SonarParams = SonarParams()) -> float:
    """Active detection radius r_c (m): the distance at which EM = 0 dB (25.03 m for Table I)."""
    return _zero_crossing(lambda d: float(echo_margin_db(d, sonar)))


def communication_range(sonar: SonarParams = SonarParams()) -> float:
    """Passive communication range (m): where the passive margin reaches 0 dB (421.7 m for Table I)."""
    s = sonar
    alpha = thorp_alpha_db_per_km(s.frequency_khz)

    def margin(d):
        tl = transmission_loss_db(d, alpha)
        return float(passive_margin_db(tl, s.source_level_db, s.noise_level_db,
                                       s.directivity_index_db, s.detection_threshold_db))

    return _zero_crossing(margin)

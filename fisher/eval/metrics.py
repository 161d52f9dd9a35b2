"""The six tracking metrics of Section V-C (Tables II and III) from an EpisodeRecord.

Every metric is taken over the states after each control step, k = 1..T (T
samples).  The initial state k = 0 is left out: it is set by the scenario, not
by the controller being evaluated.

- min-distance(k): distance (m) from the target to the nearest AUV.
  ``min_distance_mean`` / ``min_distance_std``: its mean and population
  standard deviation (ddof = 0) over k.
- consistency(k): algebraic connectivity lambda of the AUV positions at k
  (:func:`fisher.sim.connectivity.algebraic_connectivity`, Sec. III-C).
  ``consistency_mean`` / ``consistency_std``: mean and population std over k.
- ``min_obstacle_distance`` (m): the smallest distance from any AUV to any
  obstacle SURFACE (centre distance - radius) over all k; ``math.inf`` when the
  scenario has no obstacles.  Surface, not centre: the paper's expert passes
  between obstacles centred at (0, +-18 m) of radius 8 m with a reported
  10.8 m, which only the surface distance fits (SPEC.md).
- ``danger_time_s`` (s): dt_s times the number of k at which at least one AUV
  is closer than ``d_safe`` (default 8 m) to an obstacle surface (strictly
  closer: exactly d_safe is safe).

Over several episodes or training seeds, :func:`aggregate` gives the mean and
the std across them, the paper's "a +- b".
"""
from __future__ import annotations

import json
import math
import os
from typing import Any, Iterable, Mapping

import numpy as np

from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.record import EpisodeRecord, atomic_write
from fisher.sim.sonar import SonarParams
from fisher.table1 import D_SAFE_M  # Table I: the danger threshold on the obstacle-surface distance

METRIC_KEYS = ("min_distance_mean", "min_distance_std", "consistency_mean", "consistency_std",
               "min_obstacle_distance", "danger_time_s")

# Row labels of Table II, in its order.
TABLE_ROWS = (
    ("min_distance_mean", "E(min-distance) /m"),
    ("min_distance_std", "Std(min-distance) /m"),
    ("consistency_mean", "E(consistency)"),
    ("consistency_std", "Std(consistency)"),
    ("min_obstacle_distance", "Min(obs-distance) /m"),
    ("danger_time_s", "Danger time /s"),
)


def _after_steps(record: EpisodeRecord) -> slice:
    # The states k = 1..T; a record without steps has nothing to evaluate.
    if record.n_steps < 1:
        raise ValueError(f"{record!r}: has no steps (T = 0); metrics need the states after at least one step")
    return slice(1, None)


def min_distance_series(record: EpisodeRecord) -> np.ndarray:
    """(T,) distance (m) from the target to the nearest AUV after each step k = 1..T."""
    k = _after_steps(record)
    rel = record.auv_state[k, :, :2] - record.target_pos[k, None, :]
    return np.linalg.norm(rel, axis=-1).min(axis=1)


def consistency_series(record: EpisodeRecord, sonar: SonarParams = SonarParams()) -> np.ndarray:
    """(T,) algebraic connectivity lambda of the AUV positions after each step k = 1..T.

    Needs N >= 2 AUVs (lambda is the second-smallest Laplacian eigenvalue).
    """
    k = _after_steps(record)
    if record.n_agents < 2:
        raise ValueError(f"{record!r}: consistency needs N >= 2 AUVs, the record has N = {record.n_agents}")
    return np.atleast_1d(algebraic_connectivity(record.auv_state[k, :, :2], sonar))


def obstacle_distance_series(record: EpisodeRecord) -> np.ndarray:
    """(T,) smallest AUV-to-obstacle-surface distance (m) after each step k = 1..T.

    Surface distance = centre distance - radius (negative inside an obstacle);
    all ``inf`` when the record has no obstacles.
    """
    k = _after_steps(record)
    pos = record.auv_state[k, :, :2]  # (T, N, 2)
    if record.n_obstacles == 0:
        return np.full(pos.shape[0], np.inf)
    obs = record.obstacles
    centre = np.linalg.norm(pos[:, :, None, :] - obs[None, None, :, :2], axis=-1)  # (T, N, M)
    return (centre - obs[None, None, :, 2]).min(axis=(1, 2))


def metrics(record: EpisodeRecord, *, d_safe: float = D_SAFE_M,
            sonar: SonarParams = SonarParams()) -> dict[str, float]:
    """The six Section V-C metrics of one episode (definitions: module docstring).

    Returns a dict with exactly the keys of METRIC_KEYS, as Python floats;
    ``min_obstacle_distance`` is ``math.inf`` without obstacles.  Raises
    ValueError for a record with T = 0 steps or with N < 2 AUVs.
    """
    record.validate()
    dmin = min_distance_series(record)
    lam = consistency_series(record, sonar)
    dobs = obstacle_distance_series(record)
    n_danger = int(np.count_nonzero(dobs < d_safe))
    return {
        "min_distance_mean": float(dmin.mean()),
        "min_distance_std": float(dmin.std()),
        "consistency_mean": float(lam.mean()),
        "consistency_std": float(lam.std()),
        "min_obstacle_distance": float(dobs.min()) if record.n_obstacles else math.inf,
        "danger_time_s": float(record.dt_s * n_danger),
    }


def aggregate(per_episode: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Mean and std across episodes (or seeds) of each metric.

    Returns ``{key: mean, key + "_std": std}`` for every key of the inputs
    (population std, ddof = 0, like the per-episode stds).  Values that are
    ``inf`` in every episode (no obstacles) give ``inf`` with std 0; a mix of
    inf and finite values gives mean inf and std nan (undefined).
    """
    rows = list(per_episode)
    if not rows:
        raise ValueError("aggregate: needs at least one metrics dict")
    keys = list(rows[0])
    for i, row in enumerate(rows):
        if set(row) != set(keys):
            raise ValueError(f"aggregate: dict {i} has keys {sorted(row)}, dict 0 has {sorted(keys)}")
    out: dict[str, float] = {}
    for key in keys:
        values = np.array([float(row[key]) for row in rows])
        if np.all(values == values[0]):  # also covers all-inf, where np.std gives nan
            mean, std = float(values[0]), 0.0
        elif np.all(np.isfinite(values)):
            mean, std = float(values.mean()), float(values.std())
        else:
            mean, std = float(values.mean()), math.nan
        out[key] = mean
        out[key + "_std"] = std
    return out


def _fmt(x: float, digits: int) -> str:
    return "inf" if math.isinf(x) else f"{x:.{digits}f}"


def metrics_table(rows: Mapping[str, Mapping[str, float]], digits: int = 2) -> str:
    """Plain-text table in the layout of the paper's Table II.

    ``rows`` maps a column name (controller, e.g. "MPC" or "FISHER N=2") to a
    dict from :func:`metrics` or :func:`aggregate`; where ``<key>_std`` is
    present the cell reads "mean ± std" as in the paper.  Rows are the six
    metrics, columns the controllers in the order given.
    """
    if not rows:
        raise ValueError("metrics_table: needs at least one column")
    names = list(rows)
    cells = []
    for key, label in TABLE_ROWS:
        line = [label]
        for name in names:
            d = rows[name]
            if key not in d:
                raise ValueError(f"metrics_table: column {name!r} has no {key!r}")
            cell = _fmt(float(d[key]), digits)
            if key + "_std" in d:
                cell += " ± " + _fmt(float(d[key + "_std"]), digits)
            line.append(cell)
        cells.append(line)
    header = ["Experiments"] + names
    widths = [max(len(r[j]) for r in [header] + cells) for j in range(len(header))]

    def join(r: list[str]) -> str:
        return " | ".join([r[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(r[1:], widths[1:])])

    rule = "-+-".join("-" * w for w in widths)
    return "\n".join([join(header), rule] + [join(r) for r in cells])


def _json_safe(obj: Any) -> Any:
    # JSON has no inf or nan: both become null (inf = no obstacles, nan = an
    # undefined std); numpy scalars and arrays become Python numbers and lists.
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def write_metrics_json(d: Mapping[str, Any], path: str | os.PathLike) -> None:
    """Write a (possibly nested) metrics dict to ``path`` as JSON, atomically.

    Non-finite numbers are written as ``null``, since JSON has no infinity:
    ``"min_obstacle_distance": null`` means no obstacles (inf), a null ``_std``
    means undefined (nan).  The parent folder must exist.
    """
    text = json.dumps(_json_safe(d), indent=2, allow_nan=False) + "\n"
    with atomic_write(path) as f:
        f.write(text.encode("utf-8"))

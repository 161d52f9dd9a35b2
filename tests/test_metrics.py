"""Section V-C metrics, aggregation, table, JSON and plots on hand-built episodes."""
from __future__ import annotations

import json
import math
import os
import textwrap

import numpy as np
import pytest

from fisher.eval.metrics import (METRIC_KEYS, aggregate, consistency_series, metrics, metrics_table,
                                 min_distance_series, obstacle_distance_series, write_metrics_json)
from fisher.eval.plots import plot_time_series, plot_trajectories
from fisher.sim.connectivity import algebraic_connectivity
from fisher.sim.record import EpisodeRecord

DT = 0.08


def make_record(auv_xy, target_xy, obstacles=(), dt=DT, controller="test") -> EpisodeRecord:
    """Record with the given positions: auv_xy (T+1, N, 2), target_xy (T+1, 2)."""
    auv_xy = np.asarray(auv_xy, dtype=float)
    target_xy = np.asarray(target_xy, dtype=float)
    t1, n = auv_xy.shape[:2]
    state = np.zeros((t1, n, 6))
    state[:, :, :2] = auv_xy
    return EpisodeRecord(
        dt_s=dt, scenario="hand-built", seed=0, sim="sim1", reward_setting="cooperative",
        controller=controller, t_s=dt * np.arange(t1), auv_state=state, auv_vel_xy=np.zeros((t1, n, 2)),
        target_pos=target_xy, target_vel=np.zeros((t1, 2)), actions=np.zeros((t1 - 1, n, 2)),
        rewards=np.zeros((t1 - 1, n)), reward_terms=np.zeros((t1 - 1, n, 4)), obstacles=obstacles,
        terminated=False, truncated=True, termination_reason="time_limit")


def alternating_record() -> EpisodeRecord:
    """Target moving along x; the nearest AUV alternates, at 10 m (odd k) and 14 m (even k).

    The initial state (k = 0) has an AUV on the target: it must not count.
    """
    T = 6
    target = np.stack([1.2 * DT * np.arange(T + 1) * 10, np.zeros(T + 1)], axis=1)
    auv = np.zeros((T + 1, 2, 2))
    for k in range(T + 1):
        if k == 0:
            off1, off2 = (0.0, 0.0), (0.0, -30.0)
        elif k % 2:
            off1, off2 = (0.0, 10.0), (0.0, -20.0)  # AUV1 nearest, 10 m
        else:
            off1, off2 = (0.0, 30.0), (0.0, -14.0)  # AUV2 nearest, 14 m
        auv[k, 0] = target[k] + off1
        auv[k, 1] = target[k] + off2
    return make_record(auv, target)


def test_keys_and_types():
    m = metrics(alternating_record())
    assert tuple(m) == METRIC_KEYS
    assert all(type(v) is float for v in m.values())


def test_consistency_of_two_auvs_14_02_m_apart():
    T = 20
    auv = np.zeros((T + 1, 2, 2))
    auv[:, 0] = [0.0, 7.01]
    auv[:, 1] = [0.0, -7.01]
    auv += np.linspace(0, 30, T + 1)[:, None, None] * np.array([1.0, 0.0])  # translating together
    m = metrics(make_record(auv, np.zeros((T + 1, 2))))
    assert m["consistency_mean"] == pytest.approx(100.1, abs=0.05)
    assert m["consistency_std"] == pytest.approx(0.0, abs=1e-9)


def test_consistency_series_is_lambda_of_states_after_each_step():
    rng = np.random.default_rng(3)
    auv = rng.uniform(-10, 10, size=(6, 3, 2))
    rec = make_record(auv, np.zeros((6, 2)))
    lam = consistency_series(rec)
    assert lam.shape == (5,)
    np.testing.assert_allclose(lam, [algebraic_connectivity(auv[k]) for k in range(1, 6)])
    m = metrics(rec)
    assert m["consistency_mean"] == pytest.approx(lam.mean())
    assert m["consistency_std"] == pytest.approx(lam.std())


def test_min_distance_mean_and_std_with_alternating_nearest_auv():
    rec = alternating_record()
    np.testing.assert_allclose(min_distance_series(rec), [10, 14, 10, 14, 10, 14], atol=1e-12)
    m = metrics(rec)
    assert m["min_distance_mean"] == pytest.approx(12.0)
    assert m["min_distance_std"] == pytest.approx(2.0)  # population std of {10, 14}


def test_single_step_episode():
    auv = np.array([[[0, 0], [0, 14.02]], [[3, 4], [0, 14.02]]], dtype=float)
    m = metrics(make_record(auv, np.zeros((2, 2))))
    assert m["min_distance_mean"] == pytest.approx(5.0)
    assert m["min_distance_std"] == 0.0


def obstacle_record() -> EpisodeRecord:
    """Obstacle at (0, 0), radius 8 m; AUV1 on the +x axis at chosen surface distances.

    AUV2 is far away except at k = 5 (inside d_safe alone) and k = 3 (inside
    together with AUV1, which must count once).  k = 0 is at 1 m (excluded).
    """
    surf1 = [1.0, 20.0, 10.0, 7.9, 5.0, 8.0, 12.0, 7.99, 30.0]  # k = 0..8
    T = len(surf1) - 1
    auv = np.zeros((T + 1, 2, 2))
    auv[:, 0, 0] = 8.0 + np.array(surf1)
    auv[:, 1] = [0.0, -100.0]
    auv[3, 1] = [0.0, -(8.0 + 6.0)]  # 6 m from the surface, same step as AUV1's 7.9
    auv[5, 1] = [0.0, -(8.0 + 7.0)]  # 7 m, while AUV1 is at exactly 8 m (safe)
    target = auv[:, 0] + [0.0, 12.0]
    return make_record(auv, target, obstacles=[[0.0, 0.0, 8.0]])


def test_danger_time_counts_steps_with_any_auv_inside_d_safe():
    m = metrics(obstacle_record())
    # Steps inside 8 m: k = 3 (both AUVs), 4, 5 (AUV2 only), 7 -> 4 steps.
    assert m["danger_time_s"] == pytest.approx(4 * DT)
    assert m["min_obstacle_distance"] == pytest.approx(5.0)  # k = 0 (1 m) excluded


def test_danger_time_d_safe_keyword():
    rec = obstacle_record()
    # Below 10 m: k = 3, 4, 5, 7 as before (k = 2 is exactly 10 m, not counted).
    assert metrics(rec, d_safe=10.0)["danger_time_s"] == pytest.approx(4 * DT)
    assert metrics(rec, d_safe=10.5)["danger_time_s"] == pytest.approx(5 * DT)
    assert metrics(rec, d_safe=5.0)["danger_time_s"] == 0.0


def test_obstacle_distance_is_to_surface_not_centre_and_over_all_obstacles():
    # Paper's scenario 3/4 check: passing between obstacles at (0, +-18) of radius 8 at y = 0.
    T = 10
    auv = np.zeros((T + 1, 2, 2))
    auv[:, 0, 0] = np.linspace(-40, 40, T + 1)  # passes x = 0 at k = 5
    auv[:, 1] = auv[:, 0] + [-14.02, 0.0]
    obstacles = [[0.0, 18.0, 8.0], [0.0, -18.0, 8.0], [200.0, 0.0, 50.0]]
    rec = make_record(auv, auv[:, 0] + [12.0, 0.0], obstacles=obstacles)
    m = metrics(rec)
    assert m["min_obstacle_distance"] == pytest.approx(10.0)  # not the 18 m centre distance
    assert m["danger_time_s"] == 0.0
    series = obstacle_distance_series(rec)
    expected = [min(math.hypot(x - cx, y - cy) - r for (x, y) in auv[k] for (cx, cy, r) in obstacles)
                for k in range(1, T + 1)]
    np.testing.assert_allclose(series, expected)


def test_no_obstacles_gives_inf_and_no_danger():
    m = metrics(alternating_record())
    assert m["min_obstacle_distance"] == math.inf
    assert m["danger_time_s"] == 0.0


def test_zero_steps_is_an_error():
    rec = make_record(np.zeros((1, 2, 2)) + [[0, 0], [0, 14]], np.zeros((1, 2)))
    assert rec.n_steps == 0
    with pytest.raises(ValueError, match="T = 0"):
        metrics(rec)
    with pytest.raises(ValueError, match="T = 0"):
        min_distance_series(rec)


def test_aggregate_mean_and_std_over_episodes():
    a = {"x": 1.0, "y": math.inf}
    b = {"x": 3.0, "y": math.inf}
    agg = aggregate([a, b])
    assert agg == {"x": 2.0, "x_std": 1.0, "y": math.inf, "y_std": 0.0}
    mixed = aggregate([{"y": 5.0}, {"y": math.inf}])
    assert mixed["y"] == math.inf and math.isnan(mixed["y_std"])
    with pytest.raises(ValueError):
        aggregate([])
    with pytest.raises(ValueError, match="keys"):
        aggregate([{"x": 1.0}, {"z": 1.0}])


def test_metrics_table_layout():
    m1 = metrics(obstacle_record())
    m2 = aggregate([metrics(alternating_record()), metrics(alternating_record())])
    table = metrics_table({"MPC": m1, "FISHER N=2": m2})
    lines = table.splitlines()
    assert "MPC" in lines[0] and lines[0].index("MPC") < lines[0].index("FISHER N=2")
    labels = ["E(min-distance) /m", "Std(min-distance) /m", "E(consistency)", "Std(consistency)",
              "Min(obs-distance) /m", "Danger time /s"]
    assert [ln.split("|")[0].strip() for ln in lines[2:]] == labels
    assert lines[2].split("|")[2].strip() == "12.00 ± 0.00"
    assert lines[6].split("|")[1].strip() == "5.00"
    assert lines[6].split("|")[2].strip() == "inf ± 0.00"
    assert lines[7].split("|")[1].strip() == f"{4 * DT:.2f}"
    with pytest.raises(ValueError, match="danger_time_s"):
        metrics_table({"bad": {k: 0.0 for k in METRIC_KEYS[:-1]}})


def test_write_metrics_json_inf_as_null_and_atomic(tmp_path):
    m = metrics(alternating_record())
    path = tmp_path / "m.json"
    write_metrics_json({"apf": m, "n": np.int64(3)}, path)
    assert os.listdir(tmp_path) == ["m.json"]
    back = json.loads(path.read_text())
    assert back["apf"]["min_obstacle_distance"] is None
    assert back["apf"]["min_distance_mean"] == pytest.approx(12.0)
    assert back["n"] == 3
    with pytest.raises(FileNotFoundError, match="path"):
        write_metrics_json(m, tmp_path / "missing" / "m.json")


def _is_png(path) -> bool:
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n"


def test_plots_write_png(tmp_path):
    rec = obstacle_record()
    other = make_record(rec.auv_state[:5, :, :2] + 1.0, rec.target_pos[:5], obstacles=rec.obstacles,
                        controller="other")
    plot_trajectories(rec, path=tmp_path / "one.png")
    ax = plot_trajectories([rec, other], labels=["apf", "mpc"], path=tmp_path / "two.png")
    assert ax.get_aspect() == 1.0
    # Target once; 2 AUVs x 2 records, each a path and a start marker.
    assert sum(line.get_label() == "target" for line in ax.get_lines()) == 1
    plot_time_series(rec, path=tmp_path / "ts.png")
    plot_time_series(alternating_record(), path=tmp_path / "ts_free.png")  # no obstacles
    assert sorted(os.listdir(tmp_path)) == ["one.png", "ts.png", "ts_free.png", "two.png"]
    assert all(_is_png(tmp_path / n) for n in os.listdir(tmp_path))


def test_trajectory_legend_names_the_obstacles():
    rec = obstacle_record()
    labels = [t.get_text() for t in plot_trajectories(rec).get_legend().get_texts()]
    assert labels[:3] == ["target", "AUV1", "AUV2"]
    assert "obstacle" in labels and any(label.startswith("avoidance ring") for label in labels)
    free = [t.get_text() for t in plot_trajectories(alternating_record()).get_legend().get_texts()]
    assert "obstacle" not in free  # nothing to name without obstacles


def test_a_legend_below_sits_under_the_axes_and_a_bad_placement_is_refused():
    rec = obstacle_record()
    ax = plot_trajectories(rec, legend="below")
    fig = ax.figure
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert box.y1 < ax.get_window_extent().y0  # wholly under the panel: it covers no path or obstacle
    with pytest.raises(ValueError, match="legend must be 'inside' or 'below'"):
        plot_trajectories(rec, legend="outside")


def test_several_records_name_each_record_and_each_auv_once_and_long_labels_stay_in_the_panel():
    rec = obstacle_record()
    long = "FISHER + DAgger (K = 3, fine-tuned 3000 steps, labelled by apf-feedback, on layouts of scenarios 1+2+3)"
    ax = plot_trajectories([rec, rec], labels=["APF", long], legend="below")
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts[:5] == ["target", "APF", textwrap.fill(long, 44), "AUV1", "AUV2"]
    fig = ax.figure
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    panel = ax.get_window_extent()
    assert panel.x0 - 1 <= box.x0 and box.x1 <= panel.x1 + 1  # wrapped, one column: no wider than the panel

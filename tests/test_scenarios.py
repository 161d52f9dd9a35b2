"""Scenarios as data: built-in geometry, start rule, layouts, randomisation,
the JSON schema and the Fig. 5-style plots."""
import itertools
import json

import numpy as np
import pytest

from fisher.sim.scenarios import (
    Layout,
    RandomizationConfig,
    Scenario,
    default_start_positions,
    get_scenario,
    list_scenarios,
    load_scenario_json,
    obstacle_clearance_m,
    polyline_length,
    resample_polyline,
    sample_layout,
    scenario_from_dict,
    scenario_to_dict,
)

DT_S = 0.08  # 12.5 Hz control rate
FIXED = ["1", "2", "3", "4", "5", "2-cw", "2-ccw"]
GENERATED = ["G1", "G2"]


def rng(seed=0):
    return np.random.default_rng(seed)


def distances_to_polyline(points, path):
    """Distance (m) from each point (Q, 2) to the polyline path (P, 2)."""
    a, b = path[:-1], path[1:]
    ab = b - a
    u = np.clip(np.einsum("qsk,sk->qs", points[:, None, :] - a, ab) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return np.linalg.norm(a + u[..., None] * ab - points[:, None, :], axis=2).min(axis=1)


def arc_positions(points, path):
    """Arc-length coordinate (m) along path (P, 2) of each point (Q, 2) lying on it."""
    a, b = path[:-1], path[1:]
    ab = b - a
    seg = np.linalg.norm(ab, axis=1)
    u = np.clip(np.einsum("qsk,sk->qs", points[:, None, :] - a, ab) / seg**2, 0.0, 1.0)
    d = np.linalg.norm(a + u[..., None] * ab - points[:, None, :], axis=2)
    k = np.argmin(d, axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg)])
    return start[k] + u[np.arange(len(k)), k] * seg[k]


def winding_angle_rad(path, centre):
    """Signed angle the path sweeps round centre: negative = clockwise."""
    v = path - centre
    ang = np.unwrap(np.arctan2(v[:, 1], v[:, 0]))
    return ang[-1] - ang[0]


# --------------------------------------------------------------------------- built-ins


def test_builtin_names():
    assert list_scenarios() == ["1", "2", "3", "4", "5", "G1", "G2", "2-cw", "2-ccw"]
    for name in list_scenarios():
        assert get_scenario(name).name == name


@pytest.mark.parametrize("name, steps", [("1", 860), ("2", 1630), ("3", 1640), ("4", 1900)])
def test_fig5_episode_lengths(name, steps):
    s = get_scenario(name)
    layout = sample_layout(s, 2, rng())
    assert s.target_speed_mps == 1.2
    assert layout.duration_s == pytest.approx(layout.path_length_m / 1.2)
    assert layout.duration_s / DT_S == pytest.approx(steps, rel=0.05)


@pytest.mark.parametrize("name, n_obstacles", [("1", 0), ("2", 1), ("3", 2), ("4", 2), ("5", 3)])
def test_only_solid_obstacles_are_kept(name, n_obstacles):
    obs = get_scenario(name).obstacles
    assert obs.shape == (n_obstacles, 3)
    assert np.all(obs[:, 2] == 8.0)  # the 15.5 m rings are only the plotted avoidance areas


def test_scenarios_3_4_obstacles_and_clearance():
    for name in ("3", "4"):
        s = get_scenario(name)
        np.testing.assert_allclose(np.sort(s.obstacles[:, 1]), [-18.0, 18.0])
        # SPEC: the target passes the gate 10 m from each surface
        assert obstacle_clearance_m(s.target_path_xy, s.obstacles) == pytest.approx(10.0, abs=0.3)


def test_scenario5_is_dense_with_passable_gap():
    s = get_scenario("5")
    assert "not" in s.description and "paper" in s.description
    c = s.obstacles
    gaps = [np.hypot(*(p[:2] - q[:2])) - p[2] - q[2] for p, q in itertools.combinations(c, 2)]
    assert min(gaps) >= 16.0  # wide enough for a 12 m formation to reorganise through
    assert obstacle_clearance_m(s.target_path_xy, c) >= 9.9


def test_fig5_paths_are_smoothed_but_faithful():
    for name, max_curvature in (("1", 0.15), ("2", 0.08), ("3", 0.08), ("4", 0.08)):
        d = np.diff(get_scenario(name).target_path_xy, axis=0)
        seg = np.linalg.norm(d, axis=1)
        turn = np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0])))
        # turning angle per metre at every vertex: no kinks (the raw recovery has 0.3 rad corners)
        assert np.max(np.abs(turn) / (0.5 * (seg[1:] + seg[:-1]))) < max_curvature
    p2 = get_scenario("2").target_path_xy
    # scenario 2 circles the obstacle at about 20 m
    assert np.max(np.hypot(*p2.T)) == pytest.approx(np.hypot(-54.22, -20.0), abs=0.5)
    assert np.min(np.hypot(*p2.T)) == pytest.approx(19.9, abs=0.3)


def test_cw_ccw_orientation():
    cw, ccw, s2 = get_scenario("2-cw"), get_scenario("2-ccw"), get_scenario("2")
    np.testing.assert_array_equal(cw.target_path_xy, s2.target_path_xy)
    centre = cw.obstacles[0, :2]
    assert winding_angle_rad(cw.target_path_xy, centre) < -np.pi  # clockwise, most of a turn
    assert winding_angle_rad(ccw.target_path_xy, ccw.obstacles[0, :2]) > np.pi
    np.testing.assert_allclose(ccw.target_path_xy, cw.target_path_xy * [1.0, -1.0])

    # the same sign from the cross product of consecutive headings
    def turn(path):
        d = np.diff(path, axis=0)
        return np.sum(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0])

    assert turn(cw.target_path_xy) < 0.0 < turn(ccw.target_path_xy)


# --------------------------------------------------------------------------- start positions


def _check_starts(starts, target_start, n):
    assert starts.shape == (n, 2)
    pair = [np.hypot(*(a - b)) for a, b in itertools.combinations(starts, 2)]
    assert min(pair) >= 8.0
    to_target = np.hypot(*(starts - target_start).T)
    assert np.all(to_target <= 20.0)
    assert np.all(to_target >= 8.0)


@pytest.mark.parametrize("name", FIXED + GENERATED)
@pytest.mark.parametrize("n", range(2, 9))
def test_start_spacing_and_range(name, n):
    layout = sample_layout(get_scenario(name), n, rng(n), randomize=True)
    _check_starts(layout.auv_starts_xy, layout.target_path_xy[0], n)
    assert np.all(np.hypot(*(layout.auv_starts_xy - layout.target_path_xy[0]).T) < 25.0)  # sonar radius
    if layout.obstacles.size:  # nobody starts inside an obstacle
        d = np.hypot(*(layout.auv_starts_xy[:, None, :] - layout.obstacles[None, :, :2]).T).T
        assert np.all(d - layout.obstacles[:, 2] > 0.0)


def test_fig5_starts_for_two_auvs():
    for name in ("1", "2", "3", "4"):
        s = get_scenario(name)
        rel = s.start_positions(2) - s.target_path_xy[0]
        assert -11.0 < rel[0, 0] < -9.5 and 7.0 < rel[0, 1] < 8.5  # AUV1 about (-10, +8)
        assert -16.5 < rel[1, 0] < -12.5 and -8.5 < rel[1, 1] < -7.5  # AUV2 about (-13..-16, -8)
    # scenarios without stored starts use the same Fig. 5 offsets
    rel = get_scenario("5").start_positions(2) - get_scenario("5").target_path_xy[0]
    np.testing.assert_allclose(rel, [[-10.0, 8.0], [-13.0, -8.0]])


def test_default_starts_are_behind_the_heading():
    for n in range(2, 9):
        east = default_start_positions([0.0, 0.0], 0.0, n)
        north = default_start_positions([5.0, 5.0], np.pi / 2, n)
        assert np.all(east[:, 0] < 0.0)  # behind a target facing +x
        np.testing.assert_allclose(north - [5.0, 5.0], east @ np.array([[0.0, 1.0], [-1.0, 0.0]]), atol=1e-12)


def test_n_agents_validated():
    s = get_scenario("1")
    for bad in (1, 0, -3):
        with pytest.raises(ValueError, match="n_agents"):
            sample_layout(s, bad, rng())
    with pytest.raises(ValueError, match="n_agents"):
        s.start_positions(9)  # beyond the default rule, and no stored starts for 9
    with pytest.raises(ValueError, match="n_agents"):
        s.start_positions(2.5)


# --------------------------------------------------------------------------- layouts


@pytest.mark.parametrize("name", FIXED + GENERATED)
@pytest.mark.parametrize("n_points", [2, 17, 1024])
def test_layout_uniform_in_arc_length(name, n_points):
    s = get_scenario(name)
    for randomize in (False, True):
        layout = sample_layout(s, 2, rng(3), randomize=randomize, n_path_points=n_points)
        assert isinstance(layout, Layout)
        p = layout.target_path_xy.shape[0]
        # at least n_points; more where n points would shorten the path by more than 0.1 %
        assert layout.target_path_xy.shape == (p, 2) and p >= n_points
        assert layout.path_length_m >= (1 - 1e-3) * polyline_length(layout.target_path_xy[[0, -1]])
        if n_points == 1024:  # the built-ins' default resolution is enough: no refinement
            assert p == 1024
        seg = np.linalg.norm(np.diff(layout.target_path_xy, axis=0), axis=1)
        assert layout.path_length_m == pytest.approx(seg.sum())
        if p >= 1024:  # dense: the chords themselves are equal (corners cut by < 0.2 %)
            assert np.ptp(seg) <= 5e-3 * seg.mean()
        if not randomize and s.generator is None:  # exactly uniform in arc length along the scenario path
            pos = arc_positions(layout.target_path_xy, s.target_path_xy)
            np.testing.assert_allclose(pos, np.linspace(0.0, s.path_length_m(), p), atol=1e-6)
            assert layout.path_length_m >= (1 - 1e-3) * s.path_length_m()


def test_resample_polyline_helper():
    corner = [[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 10.0]]  # with a repeated point
    assert polyline_length(corner) == 20.0
    np.testing.assert_allclose(
        resample_polyline(corner, 5), [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [10.0, 5.0], [10.0, 10.0]]
    )


def test_nominal_layout_is_the_scenario_geometry():
    for name in FIXED:
        s = get_scenario(name)
        g = rng(7)
        state = g.bit_generator.state
        layout = sample_layout(s, 3, g, randomize=False, n_path_points=500)
        assert g.bit_generator.state == state  # the nominal layout draws nothing
        np.testing.assert_array_equal(layout.obstacles, s.obstacles)
        assert layout.target_speed_mps == s.target_speed_mps
        np.testing.assert_allclose(layout.target_path_xy[[0, -1]], s.target_path_xy[[0, -1]])
        assert layout.path_length_m == pytest.approx(s.path_length_m(), rel=1e-3)
        assert distances_to_polyline(layout.target_path_xy, s.target_path_xy).max() < 1e-9
        np.testing.assert_array_equal(layout.auv_starts_xy, s.start_positions(3))


def _same(a: Layout, b: Layout) -> bool:
    return (
        np.array_equal(a.target_path_xy, b.target_path_xy)
        and np.array_equal(a.obstacles, b.obstacles)
        and np.array_equal(a.auv_starts_xy, b.auv_starts_xy)
        and a.target_speed_mps == b.target_speed_mps
        and a.duration_s == b.duration_s
    )


@pytest.mark.parametrize("name", FIXED + GENERATED)
def test_seeded_reproducibility(name):
    s = get_scenario(name)
    a = sample_layout(s, 3, rng(42), randomize=True)
    b = sample_layout(s, 3, rng(42), randomize=True)
    c = sample_layout(s, 3, rng(43), randomize=True)
    assert _same(a, b)
    assert not np.allclose(a.target_path_xy, c.target_path_xy)
    assert a.target_speed_mps != c.target_speed_mps


def test_generators_ignore_randomize_flag():
    for name in GENERATED:
        s = get_scenario(name)
        a = sample_layout(s, 2, rng(1), randomize=False)
        b = sample_layout(s, 2, rng(2), randomize=False)
        assert not np.allclose(a.target_path_xy[-1], b.target_path_xy[-1])


def test_randomisation_bounds():
    s = get_scenario("4")
    nominal = s.target_path_xy
    cfg = RandomizationConfig()
    offsets, speeds = [], []
    for seed in range(40):
        lay = sample_layout(s, 2, rng(seed), randomize=True)
        speeds.append(lay.target_speed_mps)
        assert 0.8 <= lay.target_speed_mps <= 1.5
        assert lay.duration_s == pytest.approx(lay.path_length_m / lay.target_speed_mps)
        assert np.all(np.abs(lay.obstacles[:, :2] - s.obstacles[:, :2]) <= cfg.obstacle_jitter_m)
        assert np.all((7.0 <= lay.obstacles[:, 2]) & (lay.obstacles[:, 2] <= 9.0))
        np.testing.assert_allclose(lay.target_path_xy[0], nominal[0], atol=1e-9)  # start kept
        offsets.append(distances_to_polyline(lay.target_path_xy, nominal).max())
    offsets = np.array(offsets)
    assert offsets.max() <= cfg.path_jitter_m + cfg.deviation_amplitude_m + 0.1
    jitter_only = offsets[offsets < cfg.path_jitter_m + 0.05]
    assert 0.2 * 40 < len(jitter_only) < 0.95 * 40  # deviation_prob = 0.3: some bumps, not all
    assert jitter_only.max() > 0.3  # the jitter is really there
    assert np.ptp(speeds) > 0.4


def test_deviation_and_jitter_controls():
    s = get_scenario("5")
    no_noise = RandomizationConfig(path_jitter_m=0.0, deviation_prob=0.0)
    lay = sample_layout(s, 2, rng(0), randomize=True, randomization=no_noise)
    assert distances_to_polyline(lay.target_path_xy, s.target_path_xy).max() < 0.01
    bump = RandomizationConfig(path_jitter_m=0.0, deviation_prob=1.0, deviation_amplitude_m=6.0)
    devs = [distances_to_polyline(sample_layout(s, 2, rng(k), randomize=True, randomization=bump)
                                  .target_path_xy, s.target_path_xy).max() for k in range(10)]
    assert max(devs) == pytest.approx(6.0, abs=0.2)
    with pytest.raises(ValueError, match="deviation_prob"):
        RandomizationConfig(deviation_prob=1.5)
    with pytest.raises(ValueError, match="target_speed_range_mps"):
        RandomizationConfig(target_speed_range_mps=(1.0, 3.0))


def test_deviation_never_steers_target_into_obstacles():
    # Same seed with deviation_prob 0 and 1: the draws are identical, so the only
    # difference is the bump; it may not eat into the clearance below min(before, 10 m).
    always = RandomizationConfig(deviation_prob=1.0, deviation_amplitude_m=8.0)
    never = RandomizationConfig(deviation_prob=0.0, deviation_amplitude_m=8.0)
    bumped = 0
    for name in ("2", "3", "4", "5"):
        s = get_scenario(name)
        for seed in range(8):
            a = sample_layout(s, 2, rng(seed), randomize=True, randomization=always)
            b = sample_layout(s, 2, rng(seed), randomize=True, randomization=never)
            np.testing.assert_array_equal(a.obstacles, b.obstacles)
            before = obstacle_clearance_m(b.target_path_xy, b.obstacles)
            assert obstacle_clearance_m(a.target_path_xy, a.obstacles) >= min(before, 10.0) - 0.02
            bumped += not np.allclose(a.target_path_xy, b.target_path_xy)
    assert bumped >= 16  # most episodes still find a safe side for the bump


@pytest.mark.parametrize("name, n_obs", [("G1", (1, 2)), ("G2", (3, 4))])
def test_generated_layouts_keep_obstacles_clear(name, n_obs):
    s = get_scenario(name)
    counts = set()
    for seed in range(25):
        lay = sample_layout(s, 4, rng(seed))
        obs = lay.obstacles
        counts.add(obs.shape[0])
        assert n_obs[0] <= obs.shape[0] <= n_obs[1]
        assert 120.0 - 1.0 <= lay.path_length_m <= 200.0 + 1.0
        assert 0.8 <= lay.target_speed_mps <= 1.5
        assert lay.duration_s == pytest.approx(lay.path_length_m / lay.target_speed_mps)
        # surfaces >= 10 m from the target path and from every start
        assert obstacle_clearance_m(lay.target_path_xy, obs) >= 10.0 - 0.05
        starts = np.vstack([lay.target_path_xy[:1], lay.auv_starts_xy])
        d = np.hypot(*(starts[:, None, :] - obs[None, :, :2]).T).T - obs[:, 2]
        assert d.min() >= 10.0 - 1e-9
        for p, q in itertools.combinations(obs, 2):
            assert np.hypot(*(p[:2] - q[:2])) > p[2] + q[2]
        # the obstacles matter: each is within 20 m of the path
        for ob in obs:
            assert obstacle_clearance_m(lay.target_path_xy, ob[None]) <= 20.0 + 0.05
        # starts facing +x along a path that begins with a straight lead-in
        np.testing.assert_allclose(lay.target_path_xy[0], [0.0, 0.0])
        d0 = lay.target_path_xy[5] - lay.target_path_xy[0]
        assert abs(np.arctan2(d0[1], d0[0])) < 1e-6
    assert counts == set(range(n_obs[0], n_obs[1] + 1))


# --------------------------------------------------------------------------- names and JSON


@pytest.mark.parametrize(
    "alias, name",
    [(1, "1"), ("1", "1"), ("scenario1", "1"), ("Scenario 3", "3"), ("G1", "G1"), ("g1", "G1"),
     ("g2", "G2"), ("2-cw", "2-cw"), ("2-CCW", "2-ccw"), ("2_ccw", "2-ccw"), (np.int64(4), "4")],
)
def test_name_aliases(alias, name):
    assert get_scenario(alias).name == name


def test_unknown_scenario_name():
    for bad in ("7", "scenario9", "G3", "", 0, None):
        with pytest.raises(ValueError, match="scenario") as e:
            get_scenario(bad)
        assert "G1" in str(e.value) and "2-ccw" in str(e.value)  # lists what is allowed


@pytest.mark.parametrize("name", FIXED + GENERATED)
def test_json_round_trip(name, tmp_path):
    s = get_scenario(name)
    d = scenario_to_dict(s)
    file = tmp_path / f"{name}.json"
    file.write_text(json.dumps(d))
    for back in (scenario_from_dict(json.loads(json.dumps(d))), load_scenario_json(file), get_scenario(str(file))):
        assert scenario_to_dict(back) == d
        np.testing.assert_array_equal(back.target_path_xy, s.target_path_xy)
        np.testing.assert_array_equal(back.obstacles, s.obstacles)
        assert back.generator == s.generator and back.duration_s == s.duration_s


def test_minimal_user_file(tmp_path):
    file = tmp_path / "mine.json"
    file.write_text(json.dumps({"name": "mine", "target_path": [[0, 0], [100, 0]]}))
    s = get_scenario(file)
    assert s.obstacles.shape == (0, 3) and s.auv_starts_xy is None and s.target_speed_mps == 1.2
    lay = sample_layout(s, 5, rng(), n_path_points=101)
    assert lay.duration_s == pytest.approx(100.0 / 1.2)
    _check_starts(lay.auv_starts_xy, np.zeros(2), 5)


GOOD = {"name": "u", "target_path": [[0.0, 0.0], [50.0, 0.0]], "obstacles": [{"center": [25, 20], "radius_m": 8}]}


@pytest.mark.parametrize(
    "content, field",
    [
        ({k: v for k, v in GOOD.items() if k != "target_path"}, "target_path"),
        ({**GOOD, "target_path": [[0.0, 0.0]]}, "target_path"),
        ({**GOOD, "target_path": [[0.0, 0.0], [0.0, 0.0]]}, "target_path"),
        ({**GOOD, "target_path": [[0.0, 0.0], [1.0]]}, "target_path[1]"),
        ({**GOOD, "obstacles": [{"center": [25, 20], "radius_m": -8}]}, "obstacles[0].radius_m"),
        ({**GOOD, "obstacles": [{"centre": [25, 20], "radius_m": 8}]}, "obstacles[0].centre"),
        ({**GOOD, "target_path": [[0.0, float("nan")], [50.0, 0.0]]}, "target_path[0]"),
        ({**GOOD, "target_speed_mps": 3.0}, "target_speed_mps"),
        ({**GOOD, "target_speed_mps": True}, "target_speed_mps"),
        ({**GOOD, "duration_s": 0}, "duration_s"),
        ({**GOOD, "obstacle": []}, "obstacle"),
        ({**GOOD, "generator": "G7"}, "generator"),
        ({**GOOD, "name": "runs/x"}, "name"),  # it names output files
        ({**GOOD, "name": "my layout"}, "name"),
        ([1, 2, 3], "JSON object"),
    ],
)
def test_malformed_user_files(tmp_path, content, field):
    file = tmp_path / "bad.json"
    file.write_text(json.dumps(content))  # json.dumps writes NaN as the (accepted) literal NaN
    with pytest.raises(ValueError) as e:
        load_scenario_json(file)
    assert str(file) in str(e.value)
    assert field in str(e.value)


def test_not_json(tmp_path):
    file = tmp_path / "broken.json"
    file.write_text('{"name": "x", "target_path": [[0, 0], [1, 0]')
    with pytest.raises(ValueError, match="not valid JSON") as e:
        get_scenario(str(file))
    assert str(file) in str(e.value)


def test_unknown_key_error_lists_allowed_fields():
    with pytest.raises(ValueError, match="target_speed") as e:
        scenario_from_dict({**GOOD, "target_sped_mps": 1.0}, source="typo.json")
    assert "typo.json" in str(e.value) and "target_sped_mps" in str(e.value)


def test_scenario_is_immutable_and_validated():
    s = get_scenario("2")
    with pytest.raises(ValueError):
        s.target_path_xy[0, 0] = 1.0  # read-only arrays: cached built-ins cannot be corrupted
    with pytest.raises(ValueError, match="target_speed_mps"):
        Scenario("x", np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((0, 3)), target_speed_mps=2.5)
    with pytest.raises(ValueError, match="obstacles"):
        Scenario("x", np.array([[0.0, 0.0], [1.0, 0.0]]), np.ones((2, 4)))


def test_builtin_files_are_canonical():
    # the data files are exactly what scenario_to_dict writes (no hidden fields, no drift)
    from importlib import resources

    for name in list_scenarios():
        raw = json.loads((resources.files("fisher.sim") / "scenario_data" / f"{name}.json").read_text())
        assert raw == scenario_to_dict(get_scenario(name))


# --------------------------------------------------------------------------- plots


def test_plot_all_scenarios_writes_png(tmp_path):
    from fisher.eval.scenario_plots import plot_all_scenarios, plot_scenario

    (tmp_path / "figs").mkdir()  # output folders are not created automatically
    out = plot_all_scenarios(tmp_path / "figs" / "scenarios.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert [p.name for p in out.parent.iterdir()] == ["scenarios.png"]  # no temp file left behind

    ax = plot_scenario("3", n_agents=4)
    assert len(ax.patches) == 4  # two obstacles, two avoidance rings
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x (m)"
    layout = sample_layout(get_scenario("G2"), 3, rng(5))
    ax = plot_scenario(layout)
    assert len(ax.patches) == 2 * layout.obstacles.shape[0]


# --------------------------------------------------------------------------- hardening (issue 7)


def _write(tmp_path, content, name="s.json"):
    file = tmp_path / name
    file.write_text(json.dumps(content) if not isinstance(content, str) else content)
    return file


def _refused(file, *parts):
    with pytest.raises(ValueError) as e:
        load_scenario_json(file)
    msg = str(e.value)
    assert "\n" not in msg and str(file) in msg, msg
    for part in parts:
        assert part in msg, msg
    return msg


@pytest.mark.parametrize("start, parts", [
    ([25.0, 20.0], ["auv_starts[0]", "inside obstacles[0]", "allowed"]),  # at the centre
    ([25.0, 28.5], ["auv_starts[0]", "0.5 m from the surface of obstacles[0]"]),  # 0.5 m off the surface
    ([25.0, 29.0], ["auv_starts[0]", "1 m from the surface"]),  # exactly the collision distance
])
def test_start_in_or_near_an_obstacle_is_refused(tmp_path, start, parts):
    file = _write(tmp_path, {**GOOD, "auv_starts": [start, [-10.0, -8.0]]})
    _refused(file, *parts)


def test_start_clear_of_the_obstacle_is_accepted(tmp_path):
    file = _write(tmp_path, {**GOOD, "auv_starts": [[25.0, 29.5], [-10.0, -8.0]]})
    assert load_scenario_json(file).auv_starts_xy.shape == (2, 2)


@pytest.mark.parametrize("gap, ok", [(0.5, False), (1.0, False), (1.01, True)])
def test_starts_closer_than_the_collision_distance_are_refused(tmp_path, gap, ok):
    file = _write(tmp_path, {**GOOD, "auv_starts": [[-10.0, -8.0], [-10.0, -8.0 + gap]]})
    if ok:
        load_scenario_json(file)
    else:
        _refused(file, "auv_starts[1]", "auv_starts[0]", "more than 1 m apart")


def test_default_starts_inside_an_obstacle_are_refused_by_the_layout():
    # no auv_starts: the default rule puts AUV 1 at (-10, 8), here inside an obstacle
    s = scenario_from_dict({**GOOD, "obstacles": [{"center": [-10, 9], "radius_m": 3}]}, "x.json")
    with pytest.raises(ValueError, match=r"scenario 'u', 2 AUVs: field 'default start\[0\]'.*inside obstacles\[0\]"):
        sample_layout(s, 2, rng())


def test_target_path_through_an_obstacle_is_refused(tmp_path):
    file = _write(tmp_path, {**GOOD, "obstacles": [{"center": [25, 3], "radius_m": 8}]})
    _refused(file, "target_path", "passes through obstacles[0]", "5 m inside its surface", "allowed")
    # touching is not crossing; G1/G2 store only a start, so their path is not checked
    _write(tmp_path, {**GOOD, "obstacles": [{"center": [25, 8], "radius_m": 8}]}, "touch.json")
    load_scenario_json(tmp_path / "touch.json")


def test_randomised_path_into_an_obstacle_is_kept_with_a_warning():
    s = scenario_from_dict({**GOOD, "obstacles": [{"center": [25, 8.5], "radius_m": 8}]})  # 0.5 m clear
    grow = RandomizationConfig(path_jitter_m=0.0, deviation_prob=0.0, obstacle_jitter_m=0.0,
                               obstacle_radius_range_m=(9.0, 9.0))
    with pytest.warns(UserWarning, match=r"scenario 'u', randomised layout: field 'target_path' passes through"):
        lay = sample_layout(s, 2, rng(), randomize=True, randomization=grow)
    assert lay.obstacles[0, 2] == 9.0


def test_builtin_randomised_layouts_keep_clear(recwarn):
    for name in FIXED:
        for seed in range(5):
            sample_layout(get_scenario(name), 4, rng(seed), randomize=True)
    assert not [w for w in recwarn.list if "passes through" in str(w.message)]


@pytest.mark.parametrize("content, parts", [
    ({**GOOD, "target_speed_mps": 10 ** 400}, ["target_speed_mps", "finite number", "float range"]),
    ({**GOOD, "target_path": [[0, 0], [10 ** 400, 0]]}, ["target_path[1]", "finite number"]),
    ({**GOOD, "obstacles": [{"center": [25, 20], "radius_m": -10 ** 400}]}, ["obstacles[0].radius_m"]),
    ({**GOOD, "duration_s": 10 ** 400}, ["duration_s"]),
])
def test_huge_integers_are_named(tmp_path, content, parts):
    _refused(_write(tmp_path, content), *parts)


def test_integers_beyond_the_json_digit_limit(tmp_path):
    text = json.dumps({**GOOD, "start_heading_rad": 0}).replace('"start_heading_rad": 0', '"start_heading_rad": '
                                                                + "9" * 5000)
    _refused(_write(tmp_path, text), "start_heading_rad", "an integer of 5000 digits")


def test_binary_file_folder_missing_file_deep_nesting(tmp_path):
    binary = tmp_path / "noise.json"
    binary.write_bytes(b"\xff\xfe\x00\x81" + np.random.default_rng(0).bytes(200))
    _refused(binary, "not a text file", "UTF-8")
    folder = tmp_path / "folder.json"
    folder.mkdir()
    _refused(folder, "is a folder")
    with pytest.raises(ValueError, match="is a folder"):
        get_scenario(str(tmp_path))  # "/" in it: a path
    with pytest.raises(FileNotFoundError, match="nothing.json"):
        load_scenario_json(tmp_path / "nothing.json")
    _refused(_write(tmp_path, "[" * 100_000 + "]" * 100_000), "not valid JSON")


def test_coordinates_are_bounded(tmp_path):
    _refused(_write(tmp_path, {**GOOD, "target_path": [[0, 0], [1e300, 0]]}), "target_path[1]", "within +-1e+07 m")


@pytest.mark.parametrize("n_vertices, angle_deg", [(2000, 60.0), (600, 120.0)])
def test_finely_drawn_paths_keep_their_length(n_vertices, angle_deg):
    # a zigzag of 1 m legs: 1024 points 2 m apart would cut every corner (the 822 km -> 24.6 km)
    heading = np.radians(angle_deg / 2) * np.where(np.arange(n_vertices) % 2, 1.0, -1.0)
    path = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)])
    s = Scenario("zigzag", path, np.zeros((0, 3)))
    drawn = s.path_length_m()
    lay = sample_layout(s, 2, rng())
    assert lay.path_length_m == pytest.approx(drawn, rel=1e-3)
    assert lay.duration_s == pytest.approx(drawn / 1.2, rel=1e-3)  # the episode lasts as drawn
    assert lay.target_path_xy.shape[0] > 1024
    seg = np.linalg.norm(np.diff(lay.target_path_xy, axis=0), axis=1)  # chords of equal arcs
    assert seg.max() <= drawn / (lay.target_path_xy.shape[0] - 1) * (1 + 1e-9)
    # what the old fixed 1024 points kept
    assert polyline_length(resample_polyline(path, 1024)) < 0.99 * drawn


def test_resample_path_limit():
    from fisher.sim.scenarios import MAX_PATH_POINTS, resample_path

    zigzag = np.column_stack([np.arange(501) * 1.0, np.where(np.arange(501) % 2, 0.2, 0.0)])
    out = resample_path(zigzag, 16)
    assert out.shape[0] > 16 and polyline_length(out) >= (1 - 1e-3) * polyline_length(zigzag)
    with pytest.raises(ValueError, match=f"{MAX_PATH_POINTS} points"):
        resample_path(np.column_stack([np.arange(200_001) * 1e-3, np.where(np.arange(200_001) % 2, 1.0, 0.0)]), 16)


def test_long_paths_and_durations_are_bounded(tmp_path):
    # the 822 km path, and episodes beyond an hour: refused at load
    _refused(_write(tmp_path, {**GOOD, "target_path": [[0, 0], [822_000, 0]]}), "target_path", "at most 100000 m")
    _refused(_write(tmp_path, {**GOOD, "target_path": [[0, 0], [5_000, 0]], "obstacles": []}),
             "target_path", "4166.67 s", "at most 3600 s")
    _refused(_write(tmp_path, {**GOOD, "duration_s": 3601}), "duration_s", "(0, 3600] s")
    long_ok = scenario_from_dict({**GOOD, "target_path": [[0, 0], [4_000, 0]], "obstacles": []})
    assert sample_layout(long_ok, 2, rng(), dt_s=0.08).duration_s == pytest.approx(4000 / 1.2)
    with pytest.raises(ValueError, match=r"333334 steps of dt_s = 0.01 s; allowed: at most 50000 steps"):
        sample_layout(long_ok, 2, rng(), dt_s=0.01)
    # a randomised target speed can stretch an episode past the limit: refused at the layout
    slow = RandomizationConfig(target_speed_range_mps=(0.5, 0.5))
    with pytest.raises(ValueError, match=r"would last 80\d\d(\.\d+)? s .* allowed: at most 3600 s"):
        sample_layout(long_ok, 2, rng(), randomize=True, randomization=slow)


def test_builtin_layouts_and_episode_lengths_unchanged():
    # the built-ins keep exactly 1024 points and their durations (856, 1634, 1642, 1897 steps of 0.08 s)
    for name, steps in (("1", 856), ("2", 1634), ("3", 1642), ("4", 1897)):
        lay = sample_layout(get_scenario(name), 2, rng(), dt_s=DT_S)
        assert lay.target_path_xy.shape == (1024, 2)
        assert int(np.ceil(lay.duration_s / DT_S - 1e-9)) == steps


def test_kernel_reads_nan_padded_paths_of_fewer_points():
    """Rows of a batch may hold paths of different lengths, padded with NaN: the
    target moves exactly as in an unpadded array."""
    from fisher.sim.batch import BatchEnv
    from fisher.sim.config import config_with_overrides

    cfg = config_with_overrides("sim1", {"lost_time_s": 3600.0})
    plain, padded = BatchEnv("2", 2, 1, cfg), BatchEnv("2", 2, 1, cfg)
    plain.reset(seed=0)
    padded.reset(seed=0)
    p = plain.path.shape[1]
    padded.path = np.concatenate([plain.path, np.full((1, 3 * p, 2), np.nan)], axis=1)
    for _ in range(1700):  # to the end of the path
        a = np.zeros((1, 2, 2))
        r1, r2 = plain.step(a), padded.step(a)
        np.testing.assert_array_equal(plain.tgt_pos, padded.tgt_pos)
        np.testing.assert_array_equal(r1[0], r2[0])
        if r1[3][0]:
            break
    assert r1[3][0] and r2[3][0]  # both truncated at the end of the path
    np.testing.assert_allclose(padded.tgt_pos[0], plain.path[0, -1])


def test_an_episode_on_a_finely_drawn_path_lasts_as_drawn():
    """End to end: the episode on a zigzag of 1 m legs (more than 1024 points needed)
    lasts drawn length / speed, and the target ends where the drawing ends."""
    from fisher.sim.batch import BatchEnv
    from fisher.sim.config import config_with_overrides

    heading = np.radians(30.0) * np.where(np.arange(400) % 2, 1.0, -1.0)
    path = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)])
    s = Scenario("zigzag", path, np.zeros((0, 3)))
    env = BatchEnv(s, 2, 1, config_with_overrides("sim1", {"lost_time_s": 3600.0}))
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, term, trunc, _ = env.step(np.zeros((1, 2, 2)))
        steps += 1
        if term[0] or trunc[0]:
            break
    assert trunc[0]
    assert steps == pytest.approx(400.0 / 1.2 / DT_S, rel=1e-3)
    np.testing.assert_allclose(env.tgt_pos[0], path[-1], atol=1e-9)

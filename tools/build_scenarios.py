"""Build the built-in scenario files fisher/sim/scenario_data/*.json.

Run once from the repository root:

    python tools/build_scenarios.py [--source PATH/fig5_scenarios.json]

Scenarios 1-4 come from the paper's Fig. 5 as recovered from the PDF's vector
paths (shared/paper/fig5_scenarios.json): only the `solid` obstacles are kept
(the `ring`s are the plotted avoidance areas), the pink target path is smoothed
(the recovery is good to a few decimetres, and its vertices carry small kinks
that a path-following target would turn into heading jumps), and the first
points of the green/blue expert paths become the AUV1/AUV2 starts.  Scenario 5,
the CW/CCW pair and the G1/G2 generator stubs are authored here.  The package
never reads the source file at run time.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from fisher.sim.scenarios import (
    Scenario,
    polyline_length,
    resample_polyline,
    scenario_from_dict,
    scenario_to_dict,
)

REPO = Path(__file__).resolve().parents[1]
SOURCE_CANDIDATES = (REPO / "shared/paper/fig5_scenarios.json", Path("/work/shared/paper/fig5_scenarios.json"))
OUT_DIR = REPO / "fisher/sim/scenario_data"

SMOOTH_SPACING_M = 0.25  # working resolution of the smoother
SMOOTH_HALF_WINDOW_M = 2.0  # moving average over +-2 m: irons out kinks, keeps the 20 m turns
STORE_SPACING_M = 1.0  # stored polyline resolution; consumers resample anyway

DESCRIPTIONS = {
    "1": "Paper Fig. 5, scenario 1 (sparse): no obstacle; the target weaves gently eastward.",
    "2": "Paper Fig. 5, scenario 2 (sparse): one obstacle at the origin; the target runs east, "
    "goes clockwise round it at about 20 m and leaves westward.",
    "3": "Paper Fig. 5, scenario 3 (dense): obstacles at (0, +18) and (0, -18) m; the target swings "
    "clockwise round the upper one and leaves westward through the 20 m gap between them.",
    "4": "Paper Fig. 5, scenario 4 (dense): obstacles at (0, +18) and (0, -18) m; the target circles "
    "the upper one clockwise, through the gap, and leaves north-north-east.",
}


def smooth_path(xy: np.ndarray) -> np.ndarray:
    """Light moving-average smoothing of a polyline; both endpoints stay put.

    The path is first resampled uniformly so the window is a fixed arc length.
    Beyond each end it is extended by point reflection through the endpoint
    (p0 - (p_k - p0)): a symmetric window centred on the endpoint then averages
    to the endpoint itself, while kinks near the ends are smoothed with the full
    window like everywhere else.
    """
    n = int(math.ceil(polyline_length(xy) / SMOOTH_SPACING_M)) + 1
    p = resample_polyline(xy, n)
    h = int(round(SMOOTH_HALF_WINDOW_M / SMOOTH_SPACING_M))
    head = 2.0 * p[0] - p[h:0:-1]
    tail = 2.0 * p[-1] - p[-2 : -h - 2 : -1]
    ext = np.vstack([head, p, tail])
    kernel = np.ones(2 * h + 1) / (2 * h + 1)
    out = np.column_stack([np.convolve(ext[:, k], kernel, mode="valid") for k in range(2)])
    m = int(math.ceil(polyline_length(out) / STORE_SPACING_M)) + 1
    return resample_polyline(out, m)


def fig5_scenario(name: str, raw: dict) -> Scenario:
    # + 0.0 turns the source's "-0.0" coordinates into plain 0.0
    obstacles = [[c + 0.0 for c in (*o["c"], o["r"])] for o in raw["obstacles"] if o["kind"] == "solid"]
    lines = raw["lines"]
    return Scenario(
        name=name,
        # mm: rounding must not add heading noise
        target_path_xy=np.round(smooth_path(np.array(lines["pink"], dtype=float)), 3) + 0.0,
        obstacles=np.array(obstacles, dtype=float).reshape(-1, 3),
        target_speed_mps=1.2,
        auv_starts_xy=np.array([lines["green"][0], lines["blue"][0]], dtype=float),
        start_heading_rad=0.0,
        description=DESCRIPTIONS[name],
    )


def scenario5() -> Scenario:
    """Dense-obstacle variant (not drawn in the paper).

    The target runs east along y = 0 through a 20 m gate between obstacles at
    (50, +-18) (10 m from either surface, as in scenarios 3-4), then swerves
    12 m north (a sin^2 bump over x = 70..150 m, turning radius >= 27 m) round a
    third obstacle at (110, -6), passing 10 m from its surface, and ends at
    (170, 0).  A formation 12-16 m wide cannot pass the gate abreast: the AUVs
    must reorganise, which is the point of the dense scenarios.
    """
    x = np.arange(0.0, 170.0 + 1e-9, STORE_SPACING_M)
    bump = (x >= 70.0) & (x <= 150.0)
    y = np.where(bump, 12.0 * np.sin(np.pi * (x - 70.0) / 80.0) ** 2, 0.0)
    return Scenario(
        name="5",
        target_path_xy=np.round(np.column_stack([x, y]), 3),
        obstacles=np.array([[50.0, 18.0, 8.0], [50.0, -18.0, 8.0], [110.0, -6.0, 8.0]]),
        target_speed_mps=1.2,
        auv_starts_xy=None,  # default rule: Fig. 5 offsets for N = 2, arcs behind the target for more
        description="Our dense-obstacle scenario 5 (the paper names it but does not draw it): the target "
        "passes a 20 m gate between obstacles at (50, +18) and (50, -18) m, then swerves north round "
        "a third obstacle at (110, -6) m; all obstacles radius 8 m, 10 m clear of the target path.",
    )


def mirrored(s: Scenario, name: str, description: str) -> Scenario:
    """Mirror image y -> -y: clockwise turns become counter-clockwise."""
    flip = np.array([1.0, -1.0])
    obstacles = s.obstacles * np.array([1.0, -1.0, 1.0]) + 0.0  # + 0.0: no "-0.0" in the file
    starts = None if s.auv_starts_xy is None else s.auv_starts_xy * flip + 0.0
    return Scenario(
        name=name,
        target_path_xy=s.target_path_xy * flip + 0.0,
        obstacles=obstacles,
        target_speed_mps=s.target_speed_mps,
        auv_starts_xy=starts,
        start_heading_rad=-s.start_heading_rad + 0.0,
        duration_s=s.duration_s,
        description=description,
    )


def generator_stub(name: str, dense: bool) -> Scenario:
    kind = "dense, 3-4 obstacles" if dense else "sparse, 1-2 obstacles"
    return Scenario(
        name=name,
        # Only the first point (the target start) is used; the rest is a placeholder
        # of typical length so that tools that draw the nominal path show something sane.
        target_path_xy=np.array([[0.0, 0.0], [160.0, 0.0]]),
        obstacles=np.zeros((0, 3)),
        target_speed_mps=1.2,
        description=f"Generalisation scenario {name} ({kind}): every episode draws a fresh smooth target "
        "path of 120-200 m from (0, 0) heading +x, obstacles whose surfaces keep 10 m from it and "
        "from the start poses, and a target speed of 0.8-1.5 m/s. Never used for demonstrations.",
        generator=name,
    )


def to_json(d: dict) -> str:
    """JSON with one point per line: readable diffs, compact files."""
    lines = []
    for key, value in d.items():
        if key in ("target_path", "auv_starts", "obstacles"):
            items = ",\n".join("    " + json.dumps(v) for v in value)
            body = f"[\n{items}\n  ]" if value else "[]"
        else:
            body = json.dumps(value)
        lines.append(f"  {json.dumps(key)}: {body}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", type=Path, default=None, help="fig5_scenarios.json (default: shared/paper/)")
    ap.add_argument("--out", type=Path, default=OUT_DIR)
    args = ap.parse_args()
    source = args.source or next((p for p in SOURCE_CANDIDATES if p.exists()), SOURCE_CANDIDATES[0])
    fig5 = json.loads(source.read_text(encoding="utf-8"))

    scenarios = [fig5_scenario(str(i), fig5[f"scenario{i}"]) for i in (1, 2, 3, 4)]
    s2 = scenarios[1]
    scenarios.append(scenario5())
    scenarios.append(
        Scenario(**{**vars(s2), "name": "2-cw", "description": "CW task of Fig. 10: scenario 2 as drawn; "
                    "the target goes clockwise round the obstacle."})
    )
    scenarios.append(mirrored(s2, "2-ccw", "CCW task of Fig. 10: scenario 2 mirrored y -> -y; "
                              "the target goes counter-clockwise round the obstacle."))
    scenarios += [generator_stub("G1", dense=False), generator_stub("G2", dense=True)]

    args.out.mkdir(parents=True, exist_ok=True)
    for s in scenarios:
        d = scenario_to_dict(s)
        scenario_from_dict(d, source=s.name)  # the schema check the package will apply
        (args.out / f"{s.name}.json").write_text(to_json(d), encoding="utf-8")
        steps = s.path_length_m() / s.target_speed_mps / 0.08
        print(f"{s.name:>6}: {s.path_length_m():6.1f} m, {steps:5.0f} steps at 12.5 Hz, "
              f"{s.obstacles.shape[0]} obstacles -> {args.out / (s.name + '.json')}")


if __name__ == "__main__":
    main()

"""fisher reproduce fig8|fig9|table2|table3|datasets: the task grid, the demonstration choice rule, and the
quick profiles end to end in one shared folder (their outputs, and continuing without redoing)."""
import csv
import dataclasses
import math
import shutil

import numpy as np
import pytest

from fisher.cli import main
from fisher.data.dataset import load_dataset
from fisher.experiments.dagger_chain import DaggerChain
from fisher.experiments.stage2 import TRAIN_SCENARIOS, plan, run_experiment, winding_rad
from fisher.learn.demo_choice import UNMATCHED_COST_M, chart_distance, choose_demonstration, obstacle_chart


def test_full_plans_hold_the_papers_grids():
    fig8 = plan("fig8")
    assert {(o.algorithm, o.data[0].kind, o.n_agents, o.seed) for o in fig8.offline} == {
        (a, k, n, s) for a in ("maigdt", "cql") for k in ("expert", "sub-optimal") for n in (2, 3, 4)
        for s in (0, 1, 2)}
    assert {(s.algorithm, s.scenario) for s in fig8.sources} == {("madac", "1"), ("sac-ctde", "1")}
    t2 = plan("table2")
    labels = {(e.label, e.n_agents) for e in t2.evals}
    assert {("SAC+CTDE (cooperative)", 2), ("SAC+CTDE (mixed)", 2), ("SAC+CTDE (split)", 2)} <= labels
    assert {("FISHER", n) for n in (2, 3, 4)} | {("MPC", n) for n in (2, 3, 4)} <= labels
    assert {e.condition for e in t2.evals} == {"nominal", "ekf", "current-2x"}
    assert all(e.demo == "4" for e in t2.evals if e.label == "FISHER")
    # FISHER learns from the expert data of scenarios 1-5; table3 evaluates the same models.
    assert all({d.scenario for d in o.data} == set(TRAIN_SCENARIOS) for o in t2.offline)
    t3 = plan("table3")
    assert {o.name for o in t3.offline} == {o.name for o in t2.offline}
    assert {(e.scenario, e.episodes) for e in t3.evals} == {("G1", 10), ("G2", 10)}
    assert all(e.demo == "choice" for e in t3.evals if e.label == "FISHER")
    fig9 = plan("fig9")
    assert {(e.scenario, e.demo) for e in fig9.evals if e.label == "FISHER"} == {("2-cw", "2-cw"), ("2-ccw", "2-ccw")}
    assert {n for n in (e.n_agents for e in fig9.evals)} == {2, 4}
    for p in (fig8, fig9, t2, t3):  # every dataset has its source run; names are unique
        assert len({o.name for o in p.offline}) == len(p.offline)
        assert len({e.name for e in p.evals}) == len(p.evals)
        assert {(d.scenario, d.n_agents) for d in p.datasets} <= {(s.scenario, s.n_agents) for s in p.sources}
    # The safety filter adds a filtered twin of every FISHER evaluation and changes nothing else.
    t2f = plan("table2", safety_filter=True)
    plain = {e.name for e in t2.evals}
    twins = [e for e in t2f.evals if e.name not in plain]
    assert {e.name for e in t2f.evals} >= plain and t2f.offline == t2.offline and t2f.sources == t2.sources
    assert sorted((e.policy, e.condition, e.n_agents, e.seed) for e in twins) == sorted(
        (e.policy, e.condition, e.n_agents, e.seed) for e in t2.evals if e.label == "FISHER")
    assert all(e.safety_filter and e.label == "FISHER + CBF filter" and e.name.endswith("_cbf_5ep") for e in twins)
    for bad in ("fig8", "fig9", "datasets"):
        with pytest.raises(ValueError, match="safety_filter must be True or False"):
            plan(bad, safety_filter=True)
    with pytest.raises(ValueError, match="agents must be a subset"):
        plan("table2", quick=True, agents=[3])
    with pytest.raises(ValueError, match="experiment must be one of"):
        plan("fig6")


def test_algorithms_pick_a_subset_of_the_learners_and_keep_the_experts():
    full = plan("table2", agents=[2], seeds=[0])
    baselines = plan("table2", agents=[2], seeds=[0], algorithms=["sac-ctde"])
    # Only the SAC+CTDE source runs: no MADAC sources, no datasets, no offline runs.
    assert {s.algorithm for s in baselines.sources} == {"sac-ctde"}
    assert {s.name for s in baselines.sources} < {s.name for s in full.sources}
    assert not baselines.datasets and not baselines.offline
    assert {e.label for e in baselines.evals} == {"APF", "MPC"} | {f"SAC+CTDE ({k})" for k in
                                                                    ("cooperative", "mixed", "split")}
    fisher_only = plan("table2", agents=[2], seeds=[0], algorithms=["maigdt"])
    assert {e.label for e in fisher_only.evals} == {"APF", "MPC", "FISHER"}
    assert {s.algorithm for s in fisher_only.sources} == {"madac"} and fisher_only.offline
    assert {o.algorithm for o in plan("fig8", algorithms=["cql"]).offline} == {"cql"}
    for bad in (["gail-ppo"], [], ["sac-ctde", "cql"]):
        with pytest.raises(ValueError, match="algorithms must be a non-empty subset of"):
            plan("table2", algorithms=bad)


def test_the_datasets_plan_is_both_kinds_over_scenarios_1_to_5_and_every_n():
    p = plan("datasets")
    assert {(d.kind, d.scenario, d.n_agents) for d in p.datasets} == {
        (k, s, n) for k in ("expert", "sub-optimal") for s in TRAIN_SCENARIOS for n in (2, 3, 4)}
    assert not p.offline and not p.evals
    assert {(s.algorithm, s.scenario, s.n_agents, s.seed) for s in p.sources} == {
        (a, s, n, 0) for a in ("madac", "sac-ctde") for s in TRAIN_SCENARIOS for n in (2, 3, 4)}
    # The sources are the other experiments' own: table2's FISHER data, fig8's sub-optimal data.
    assert {s.name for s in plan("table2", algorithms=["maigdt"]).sources} < {s.name for s in p.sources}
    assert {s.name for s in plan("fig8").sources} < {s.name for s in p.sources}
    assert {d.kind for d in plan("datasets", algorithms=["sac-ctde"], agents=[3]).datasets} == {"sub-optimal"}
    with pytest.raises(ValueError, match="seeds \\(--seeds\\): datasets takes none"):
        plan("datasets", seeds=[0])
    # It runs in a folder made with another offline budget (the datasets do not depend on it).
    assert plan("datasets", steps=500).folder_settings() == plan("table2", steps=500).folder_settings()


def test_obstacle_chart_is_in_the_targets_start_frame():
    obstacles = np.array([[10.0, 20.0, 5.0]])
    chart = obstacle_chart(obstacles, target_pos=[10.0, 0.0], target_vel=[0.0, 1.2])  # heading +y
    np.testing.assert_allclose(chart, [[20.0, 0.0, 5.0]], atol=1e-12)  # straight ahead, 20 m


def test_chart_distance_counts_obstacles_first_then_arrangement():
    a = np.array([[30.0, 10.0, 6.0], [60.0, -10.0, 6.0]])
    assert chart_distance(a, a[::-1]) == pytest.approx(0.0)  # order does not matter
    near = a + [1.0, 0.0, 0.0]
    assert chart_distance(a, near) == pytest.approx(2.0)
    assert chart_distance(a, a[:1]) == pytest.approx(UNMATCHED_COST_M)
    assert chart_distance(np.zeros((0, 3)), a) == pytest.approx(2 * UNMATCHED_COST_M)
    far_two = a + [15.0, 15.0, 0.0]  # same count, far away: still nearer than a different count
    assert choose_demonstration([a[:1], far_two, np.zeros((0, 3))], a) == 1
    assert choose_demonstration([far_two, near], a) == 1


def test_the_demonstrated_side_is_the_sign_of_the_winding(tmp_path):
    from fisher.data.rollout import rollout
    from fisher.policies import make_policy
    from fisher.sim.env import make_env
    signs = {}
    for task in ("2-cw", "2-ccw"):
        rec = rollout(make_env(task, 2, sim="sim2"), make_policy("apf"), seed=0)
        signs[task] = winding_rad(rec)
    assert signs["2-cw"] < -math.pi / 2 and signs["2-ccw"] > math.pi / 2


def test_the_winding_is_the_signed_angle_the_centroid_sweeps_round_the_first_obstacle():
    class Path:  # the two fields winding_rad reads
        def __init__(self, xy, obstacles):
            self.auv_state = np.stack([xy + [0.0, 1.0], xy - [0.0, 1.0]], axis=1)  # two AUVs about the centroid
            self.obstacles, self.n_obstacles = np.asarray(obstacles, float), len(obstacles)
    x = np.linspace(-30.0, 30.0, 61)
    over = np.stack([x, 20.0 - np.abs(x) / 3.0], axis=1)  # left to right above the obstacle at (0, 0)
    assert winding_rad(Path(over, [[0.0, 0.0, 8.0]])) == pytest.approx(-(np.pi - 2 * np.arctan(10 / 30)))
    assert winding_rad(Path(over * [1.0, -1.0], [[0.0, 0.0, 8.0]])) > 0  # below it: counter-clockwise
    theta = np.linspace(0.0, 2 * np.pi, 50)
    circle = np.stack([15 * np.cos(theta) + 5.0, 15 * np.sin(theta)], axis=1)  # a full CCW turn round (5, 0)
    assert winding_rad(Path(circle, [[5.0, 0.0, 8.0], [-40.0, 0.0, 8.0]])) == pytest.approx(2 * np.pi)
    assert winding_rad(Path(over, [])) == 0.0


@pytest.fixture(scope="module")
def quick_stage2(tmp_path_factory):
    """All five quick profiles in one folder, as a user sharing OUT would run them."""
    out = tmp_path_factory.mktemp("stage2")
    results = {name: run_experiment(name, out, quick=True, progress=False,
                                    safety_filter=name in ("table2", "table3"))
               for name in ("table2", "table3", "fig9", "fig8", "datasets")}
    return out, results


def _read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_quick_tables_have_every_row_and_condition(quick_stage2):
    out, results = quick_stage2
    t2 = _read(out / "table2.csv")
    assert {(r["condition"], r["label"]) for r in t2} == {
        (c, lab) for c in ("nominal", "ekf", "current-2x")
        for lab in ("APF", "SAC+CTDE (cooperative)", "SAC+CTDE (mixed)", "SAC+CTDE (split)", "FISHER",
                    "FISHER + CBF filter")}
    # The filter's rows: the same models kept out of the danger zone, in every condition.
    filtered = [r for r in t2 if r["label"] == "FISHER + CBF filter"]
    assert all(float(r["danger_time_s"]) == 0.0 and float(r["min_obstacle_distance"]) > 8.0 for r in filtered)
    assert "CBF filter (not in the paper)" in (out / "table2.md").read_text()
    assert all(r["n_agents"] == "2" and r["episodes"] == "1" for r in t2)
    # The conditions reach the environment: FISHER's inputs differ, so its path does.
    fisher = {r["condition"]: float(r["min_distance_mean"]) for r in t2 if r["label"] == "FISHER"}
    assert len(set(fisher.values())) == 3
    text = (out / "table2.md").read_text()
    assert "Target from the EKF" in text and "Twice the default current" in text and "| 2 | FISHER |" in text
    # The experts read the true state: their EKF row is their nominal one, not evaluated again.
    apf = {r["condition"]: r for r in t2 if r["label"] == "APF"}
    assert apf["ekf"]["evaluated_in"] == "nominal" and apf["nominal"]["evaluated_in"] == "nominal"
    assert apf["ekf"]["min_distance_mean"] == apf["nominal"]["min_distance_mean"]
    assert not list((out / "evals").glob("apf_*_ekf_*.json"))
    t3 = _read(out / "table3.csv")
    assert {(r["scenario"], r["label"]) for r in t3} == {(g, lab) for g in ("G1", "G2")
                                                         for lab in ("APF", "FISHER", "FISHER + CBF filter")}
    chosen = {(r["scenario"], r["label"]): r["demonstrations"] for r in t3 if r["label"].startswith("FISHER")}
    assert all(c.split("/")[0] in TRAIN_SCENARIOS for c in chosen.values())  # only scenarios 1-5
    for g in ("G1", "G2"):  # through the filter, the same choice of demonstration
        assert chosen[(g, "FISHER + CBF filter")] == chosen[(g, "FISHER")]
        # ... listed once for the cell in the table's note
        lines = [ln for ln in (out / "table3.md").read_text().splitlines() if ln.startswith(f"- {g}, N = 2")]
        assert lines == [f"- {g}, N = 2: {chosen[(g, 'FISHER')]}"]
    for name in ("table2", "table3", "fig8", "fig9"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_quick_figures_have_their_curves_and_sides(quick_stage2):
    out, results = quick_stage2
    f8 = _read(out / "fig8.csv")
    assert {(r["algorithm"], r["dataset"]) for r in f8} == {(a, k) for a in ("maigdt", "cql")
                                                            for k in ("expert", "sub-optimal")}
    assert {r["step"] for r in f8} == {"20", "40"}
    assert "| 2 | sub-optimal | CQL |" in (out / "fig8.md").read_text()
    # The sub-optimal data really are SAC+CTDE's episodes, the expert data MADAC's.
    assert load_dataset(out / "datasets" / "sub-optimal_s1_n2.npz").metadata["expert"].startswith("sac-ctde:")
    assert load_dataset(out / "datasets" / "expert_s1_n2.npz").metadata["expert"].startswith("madac:")
    f9 = _read(out / "fig9.csv")
    assert {(r["task"], r["controller"]) for r in f9} == {(t, c) for t in ("2-cw", "2-ccw") for c in ("FISHER", "APF")}
    demo_side = {r["task"]: float(r["demonstration_winding_rad"]) for r in f9}
    assert demo_side["2-cw"] < 0 < demo_side["2-ccw"]
    md = (out / "fig9.md").read_text().splitlines()
    for task in ("2-cw", "2-ccw"):
        # APF, evaluated on fresh layouts of the task, goes round on the task's side in every episode ...
        apf = [float(r["winding_rad"]) for r in f9 if (r["task"], r["controller"]) == (task, "APF")]
        assert apf and all(np.sign(w) == np.sign(demo_side[task]) for w in apf)
        # ... and the table's "same side" count is FISHER's episodes whose sign is the demonstration's.
        fisher = [float(r["winding_rad"]) for r in f9 if (r["task"], r["controller"]) == (task, "FISHER")]
        same = sum(np.sign(w) == np.sign(demo_side[task]) for w in fisher)
        (row,) = [line for line in md if line.startswith(f"| 2 | {task} |")]
        assert f"| {same}/{len(fisher)} |" in row
        # ... beside FISHER's mean danger time and its full-length episodes, from the same episodes.
        eps = [r for r in f9 if (r["task"], r["controller"]) == (task, "FISHER")]
        danger = np.mean([float(r["danger_time_s"]) for r in eps])
        full = sum(r["ending"] == "time_limit" for r in eps)
        assert f"| {same}/{len(fisher)} | {danger:.2f} | {full}/{len(eps)} |" in row
    assert (out / "fig8_trajectories.png").is_file()


def test_quick_datasets_table_lists_every_dataset_with_its_source(quick_stage2):
    out, _ = quick_stage2
    rows = _read(out / "datasets.csv")
    assert {(r["kind"], r["scenario"], r["n_agents"]) for r in rows} == {
        (k, s, "2") for k in ("expert", "sub-optimal") for s in ("1", "4")}
    for r in rows:
        ds = load_dataset(out / "datasets" / r["file"])
        assert ds.metadata["expert"] == f"{'madac' if r['kind'] == 'expert' else 'sac-ctde'}:{r['source']}"
        assert int(r["episodes"]) == len(ds.episodes) and int(r["steps"]) == sum(e.n_steps for e in ds.episodes)
        assert int(r["full"]) == sum(e.termination_reason == "time_limit" for e in ds.episodes)
        assert float(r["min_distance_mean"]) > 0
    assert (out / "datasets.png").stat().st_size > 10_000
    assert "| 2 | sub-optimal | 4 | `sac-ctde_cooperative_s4_n2_seed0` |" in (out / "datasets.md").read_text()


def test_report_rewrites_the_tables_from_the_finished_tasks_alone(quick_stage2, tmp_path):
    from fisher.experiments.folder import stamp_folder
    from fisher.experiments.stage2 import report_experiment
    out, _ = quick_stage2
    evals = sorted((out / "evals").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in evals]
    for name in ("table2", "fig8", "datasets"):
        before = _read(out / f"{name}.csv")
        (out / f"{name}.csv").unlink()
        assert report_experiment(name, out, quick=True, safety_filter=name == "table2") is not None
        assert _read(out / f"{name}.csv") == before
    assert [p.stat().st_mtime_ns for p in evals] == stamps  # nothing evaluated again
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    stamp_folder(fresh, plan("fig8", quick=True).folder_settings())
    assert report_experiment("fig8", fresh, quick=True) is None  # nothing done: nothing written
    assert sorted(p.name for p in fresh.iterdir()) == ["experiment.json"]


def test_report_leaves_out_what_is_not_done(quick_stage2, tmp_path):
    # A copy of the folder with G2's evaluations gone and one dataset file from another recording.
    import shutil
    from fisher.experiments.stage2 import report_experiment
    out = tmp_path / "copy"
    shutil.copytree(quick_stage2[0], out)
    for p in (out / "evals").glob("*_sG2_*"):
        p.unlink()
    shutil.copy(out / "datasets" / "expert_s4_n2.npz", out / "datasets" / "expert_s1_n2.npz")
    assert report_experiment("table3", out, quick=True) is not None  # no G2 panel to draw: left out
    assert {r["scenario"] for r in _read(out / "table3.csv")} == {"G1"}
    assert report_experiment("datasets", out, quick=True) is not None
    listed = {(r["kind"], r["scenario"]) for r in _read(out / "datasets.csv")}
    assert ("expert", "1") not in listed and ("expert", "4") in listed and ("sub-optimal", "1") in listed


def test_a_run_extended_past_the_budget_by_hand_is_not_shown_as_the_experiments(quick_stage2, tmp_path):
    import shutil
    from fisher.experiments.stage2 import report_experiment
    from fisher.learn.offline import train_offline
    out = tmp_path / "copy"
    shutil.copytree(quick_stage2[0], out)
    runs = sorted(p.name for p in (out / "runs").glob("maigdt_expert_s1_on1_n2_seed0"))
    assert runs, sorted(p.name for p in (out / "runs").iterdir())
    steps = {r["step"] for r in _read(out / "fig8.csv") if r["algorithm"] == "maigdt" and r["dataset"] == "expert"}
    assert steps == {"20", "40"}
    train_offline(None, None, None, out / "runs" / runs[0], resume=True, progress=False, extend_to=60)
    assert report_experiment("fig8", out, quick=True) is not None
    shown = {(r["algorithm"], r["dataset"]) for r in _read(out / "fig8.csv")}
    assert ("maigdt", "expert") not in shown and ("cql", "expert") in shown


def test_rerunning_reads_everything_back(quick_stage2):
    out, _ = quick_stage2
    ckpts = sorted((out / "runs").glob("*/checkpoint.safetensors")) + sorted((out / "evals").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in ckpts]
    before = _read(out / "table2.csv")
    run_experiment("table2", out, quick=True, progress=False, safety_filter=True)  # as the fixture ran it
    assert [p.stat().st_mtime_ns for p in ckpts] == stamps
    assert _read(out / "table2.csv") == before


def test_a_call_for_part_of_the_grid_writes_the_whole_table_done_so_far(quick_stage2):
    out, _ = quick_stage2
    before = _read(out / "table2.csv")
    result = run_experiment("table2", out, quick=True, progress=False, algorithms=["sac-ctde"], safety_filter=True)
    assert not result["plan"].offline  # this call's own tasks: no FISHER
    assert _read(out / "table2.csv") == before  # the table still has FISHER's rows, done before


def test_mpc_is_evaluated_without_the_real_time_deadline(tmp_path):
    from fisher.experiments.stage2 import EvalSpec, _build_policy
    policy = _build_policy(EvalSpec("MPC", "mpc", "4", 2), tmp_path)
    assert policy.config.solve_time_fraction is None


def test_cli_refuses_stage1_options_and_bad_grids(tmp_path, capsys):
    for argv, message in ((["--episodes", "5"], "options of fig6/fig7 only"),
                          (["--agents", "3", "--quick"], "agents must be a subset")):
        out = tmp_path / "x"
        assert main(["reproduce", "table2", "--out", str(out), *argv]) == 2
        assert message in capsys.readouterr().err
        assert not out.exists()


def test_the_offline_budget_is_an_option_stamped_on_the_folder(tmp_path, capsys):
    from fisher.experiments.folder import stamp_folder
    from fisher.experiments.stage2 import _offline_configs
    p = plan("table2", steps=500)
    assert p.steps == 500 and plan("table2").steps == 20_000 and plan("table2", quick=True).steps == 40
    o = p.offline[0]
    assert _offline_configs(o, False, None, p.steps)[1].steps == 500
    # The default is not stamped (folders made before the option continue); another budget is.
    assert "offline_steps" not in plan("table2").folder_settings()
    assert p.folder_settings()["offline_steps"] == 500
    with pytest.raises(ValueError, match="steps must be an integer"):
        plan("table2", steps=0)
    out = tmp_path / "t2"
    out.mkdir()
    stamp_folder(out, plan("table2").folder_settings())
    assert main(["reproduce", "table2", "--out", str(out), "--steps", "500"]) == 2  # refused before any work
    assert "offline_steps" in capsys.readouterr().err and sorted(p.name for p in out.iterdir()) == ["experiment.json"]
    assert main(["reproduce", "fig6", "--out", str(tmp_path / "f6"), "--steps", "500"]) == 2
    assert "--steps: an option of the stage-2" in capsys.readouterr().err and not (tmp_path / "f6").exists()


def test_run_experiment_hands_its_offline_budget_to_every_offline_task(tmp_path, monkeypatch):
    # The phases are replaced by a recorder: what matters is what each offline task is given.
    from fisher.experiments import stage2, stage2_outputs
    calls = {}

    def fake_demos(out, scenario, n, k, total):
        path = out / "demos" / f"demos_{scenario}_n{n}_apf_{total}.npz"
        path.parent.mkdir(exist_ok=True)
        path.touch()
        return path

    def record(fn, tasks, *args):
        calls[fn.__name__] = tasks
        return [[] if fn.__name__ == "offline_one" else None for _ in tasks]
    monkeypatch.setattr(stage2, "_demos", fake_demos)
    monkeypatch.setattr(stage2, "_reference", lambda out, spec: {})
    monkeypatch.setattr(stage2, "_phase", record)
    monkeypatch.setattr(stage2, "completed", lambda out, full, result: result)
    monkeypatch.setattr(stage2_outputs, "write", lambda *a, **k: None)
    run_experiment("fig8", tmp_path / "f8", quick=True, progress=False, steps=60)
    offline = calls["offline_one"]
    assert offline and all(task[6] == 60 and task[7] is None for task in offline)  # (steps, no initial model)
    assert '"offline_steps": 60' in (tmp_path / "f8" / "experiment.json").read_text()
    run_experiment("fig8", tmp_path / "f8", quick=True, progress=False, steps=60, history_weight=2.0)
    weights = {task[0]["algorithm"]: task[0]["history_weight"] for task in calls["offline_one"]}
    assert weights == {"maigdt": 2.0, "cql": 0.0}


def test_the_history_weight_names_maigdt_runs_and_shares_the_rest_of_the_folder(tmp_path, capsys):
    from fisher.experiments.stage2 import _offline_configs
    paper, hw = plan("fig8"), plan("fig8", history_weight=1.0)
    # The paper's loss keeps the names of the runs made before the option existed.
    assert "maigdt_expert_s1_on1_n2_seed0" in {o.name for o in paper.offline}
    assert plan("table2").offline[0].name == "maigdt_expert_s1+2+3+4+5_on4_n2_seed0"
    # With the term: every MAIGDT run is another run, named for it; CQL's, the sources, the datasets,
    # the experts' evaluations and the folder's stamp are shared.
    by_name = {o.name: o for o in hw.offline}
    for o in paper.offline:
        twin = o.name + "_hw1" if o.algorithm == "maigdt" else o.name
        assert twin in by_name and by_name[twin].history_weight == (1.0 if o.algorithm == "maigdt" else 0.0)
        if o.algorithm == "maigdt":
            assert _offline_configs(by_name[twin], False, None)[0].model.history_weight == 1.0
    assert hw.sources == paper.sources and hw.datasets == paper.datasets
    assert hw.folder_settings() == paper.folder_settings()
    for name in ("table2", "table3", "fig9"):
        p1 = plan(name, history_weight=0.5)
        assert p1.offline and all(o.name.endswith("_hw0.5") for o in p1.offline)
        assert {e.name for e in p1.evals if e.label in ("APF", "MPC")} == \
            {e.name for e in plan(name).evals if e.label in ("APF", "MPC")}
    with pytest.raises(ValueError, match=r"history_weight must be a number in \[0, 1e6\)"):
        plan("table2", history_weight=-1.0)
    with pytest.raises(ValueError, match="history_weight: datasets trains no MAIGDT"):
        plan("datasets", history_weight=1.0)
    assert main(["reproduce", "fig6", "--out", str(tmp_path / "f6"), "--history-weight", "1"]) == 2
    assert "--history-weight: MAIGDT's" in capsys.readouterr().err and not (tmp_path / "f6").exists()
    assert main(["reproduce", "datasets", "--out", str(tmp_path / "d"), "--history-weight", "1"]) == 2
    assert "datasets trains no MAIGDT" in capsys.readouterr().err and not (tmp_path / "d").exists()


def test_no_action_tokens_names_maigdt_runs_and_reaches_their_model(tmp_path, capsys):
    from fisher.experiments.stage2 import _offline_configs
    paper, na = plan("fig8"), plan("fig8", action_tokens=False)
    by_name = {o.name: o for o in na.offline}
    for o in paper.offline:
        twin = o.name + "_noact" if o.algorithm == "maigdt" else o.name
        assert twin in by_name and by_name[twin].action_tokens is (o.algorithm != "maigdt")
    maigdt = [o for o in na.offline if o.algorithm == "maigdt"]
    assert maigdt and all(_offline_configs(o, False, None)[0].model.action_tokens is False for o in maigdt)
    assert na.sources == paper.sources and na.datasets == paper.datasets
    assert na.folder_settings() == paper.folder_settings()
    both = plan("table2", history_weight=1.0, action_tokens=False)
    assert all(o.name.endswith("_hw1_noact") for o in both.offline)
    with pytest.raises(ValueError, match="action_tokens must be True or False"):
        plan("table2", action_tokens=0)
    with pytest.raises(ValueError, match="action_tokens must be True or False"):
        plan("datasets", action_tokens=False)
    assert main(["reproduce", "fig7", "--out", str(tmp_path / "f7"), "--no-action-tokens"]) == 2
    assert "--no-action-tokens: MAIGDT's" in capsys.readouterr().err and not (tmp_path / "f7").exists()


def test_a_learner_row_of_one_seed_shows_no_spread_and_every_row_its_seeds():
    from fisher.eval.metrics import METRIC_KEYS
    from fisher.experiments.stage2_outputs import metrics_markdown

    def row(label, seeds):
        return dict(label=label, seeds=seeds, episodes=5 * max(seeds, 1), full=4,
                    **{k: 12.345 for k in METRIC_KEYS}, **{k + "_sd": 0.5 for k in METRIC_KEYS})

    lines = metrics_markdown([row("APF", 0), row("FISHER", 1), row("SAC", 3)], ("label",)).splitlines()
    assert lines[0].endswith("| full episodes | training seeds |")
    apf, one, three = lines[2:]
    assert "12.35 +- 0.50" in apf and apf.endswith("| 4/5 | - |")
    assert "+-" not in one and "| 12.35 |" in one and one.endswith("| 4/5 | 1 |")
    assert three.count("12.35 +- 0.50") == len(METRIC_KEYS) and three.endswith("| 4/15 | 3 |")


def test_a_title_names_maigdts_options_in_one_note():
    from fisher.experiments.stage2_outputs import _note
    assert _note(False, plan("table2")) == ""
    assert _note(False, plan("table2", history_weight=1.0)) == \
        " (MAIGDT with the history term, W = 1; not in the paper)"
    both = _note(True, plan("table2", history_weight=0.5, action_tokens=False))
    assert both.startswith(" (MAIGDT with the history term, W = 0.5 and without past actions in its history; "
                           "not in the paper) (quick profile")
    assert both.count("not in the paper") == 1
    assert "(quick profile: tiny networks and budgets" in _note(True, plan("table2", quick=True))
    shipped = _note(True, plan("table2", quick=True, shipped_sources=True))
    assert "from the shipped source policies" in shipped and "tiny networks (the shipped sources full size)" in shipped


def test_shipped_sources_record_the_expert_datasets_with_the_shipped_policies(tmp_path, capsys):
    from fisher.experiments.stage2 import _source, check_dataset_sources, finished_dataset, in_folder
    from fisher.learn.pretrained import pretrained, pretrained_path
    from fisher.learn.runfiles import file_digest
    p = plan("datasets", quick=True, shipped_sources=True)
    # Scenarios 1 and 4 ship a MADAC policy at N = 2: no MADAC run is planned; the sources planned are those of
    # the datasets with no shipped policy.
    assert not any(s.algorithm == "madac" for s in p.sources)
    assert {(s.algorithm, s.scenario) for s in p.sources} == \
        {("sac-ctde", d.scenario) for d in p.datasets if d.kind == "sub-optimal" and p.shipped(d) is None}
    assert [s.name for s in plan("datasets", quick=True).sources if s.algorithm == "madac"]
    assert p.folder_settings()["shipped_sources"] is True
    assert "shipped_sources" not in plan("datasets", quick=True).folder_settings()  # old folders stay valid
    with pytest.raises(ValueError, match="shipped_sources must be True or False"):
        plan("datasets", quick=True, shipped_sources="yes")

    out = tmp_path / "d"
    run_experiment("datasets", out, quick=True, progress=False, algorithms=["madac"], shipped_sources=True)
    assert not (out / "runs").exists() or not any((out / "runs").iterdir())  # nothing trained
    for scenario in ("1", "4"):
        d = next(d for d in p.datasets if (d.kind, d.scenario) == ("expert", scenario))
        shipped = pretrained_path("madac", scenario, 2)
        ds = finished_dataset(out, d, p)
        assert ds is not None
        assert ds.metadata["expert"] == f"madac:shipped:{shipped.name}@{file_digest(shipped)[:12]}"
        # The recorded labels are that policy's own deterministic actions on the recorded observations.
        policy, rec = pretrained("madac", scenario, 2), ds.episodes[0]
        obs = rec.extras["observations"]
        for k in (0, rec.n_steps // 2, rec.n_steps - 1):
            np.testing.assert_allclose(rec.actions[k], policy.act(obs[k]), atol=1e-5)
    # Another source is another dataset: a plan without the option does not take these as its own, and a
    # folder whose files came from another source than the plan's is refused before any work.
    assert finished_dataset(out, p.datasets[0], plan("datasets", quick=True)) is None
    with pytest.raises(ValueError, match="holds datasets of other sources"):
        check_dataset_sources(plan("datasets", quick=True), out)
    table = (out / "datasets.md").read_text()
    digest = file_digest(pretrained_path("madac", "1", 2))[:12]
    assert f"`shipped madac_s1_n2.safetensors@{digest}` | - |" in table and "shipped source policies" in table
    # From the command line: continuing the finished folder trains and records nothing; --report rewrites it.
    before = {f: f.stat().st_mtime_ns for f in (out / "datasets").glob("*.npz")}
    assert main(["reproduce", "datasets", "--out", str(out), "--quick", "--algorithms", "madac", "--shipped-sources",
                 "--quiet"]) == 0
    assert {f: f.stat().st_mtime_ns for f in (out / "datasets").glob("*.npz")} == before
    (out / "datasets.md").unlink()
    assert main(["reproduce", "datasets", "--out", str(out), "--quick", "--report", "--shipped-sources"]) == 0
    assert "shipped madac_s4_n2.safetensors@" in (out / "datasets.md").read_text()
    # The folder is stamped: continuing it without the option is refused before any work, as is a stage-1 figure.
    assert main(["reproduce", "datasets", "--out", str(out), "--quick", "--algorithms", "madac"]) == 2
    assert "shipped_sources" in capsys.readouterr().err
    assert main(["reproduce", "fig6", "--out", str(tmp_path / "f6"), "--shipped-sources"]) == 2
    assert "--shipped-sources: an option of the stage-2" in capsys.readouterr().err and not (tmp_path / "f6").exists()
    # A source run the folder already holds stays its dataset's source (a policy shipped since changes nothing).
    run = out / "runs" / _source(p.datasets[1], True, 0.0).name
    run.mkdir(parents=True)
    (run / "checkpoint.safetensors").touch()
    q = in_folder(p, out)
    assert q.own_sources == (p.datasets[1].name,) and q.shipped(p.datasets[1]) is None
    assert run.name in {s.name for s in q.sources} and q.shipped(p.datasets[0]) is not None


def test_shipped_sources_train_what_does_not_ship_and_refuse_an_experiment_with_none(tmp_path, monkeypatch):
    p = plan("datasets", agents=[4], shipped_sources=True, algorithms=["madac"])
    shipped = {d.scenario for d in p.datasets if p.shipped(d)}
    assert shipped and {s.scenario for s in p.sources} == {d.scenario for d in p.datasets} - shipped
    # fig9's 2-cw datasets come from scenario 2's shipped MADAC files (one layout); its 2-ccw sources train.
    f9 = plan("fig9", shipped_sources=True)
    assert {(d.scenario, d.n_agents) for d in f9.datasets if f9.shipped(d)} == {("2-cw", 2), ("2-cw", 4)}
    assert {(s.scenario, s.n_agents) for s in f9.sources} == {("2-ccw", 2), ("2-ccw", 4)}
    monkeypatch.setattr("fisher.learn.pretrained.pretrained_folder", lambda: tmp_path)  # nothing ships
    with pytest.raises(ValueError, match="no dataset of fig9 has a shipped source policy"):
        plan("fig9", shipped_sources=True)


def test_a_shipped_source_task_loads_only_the_file_its_digest_names(tmp_path):
    from fisher.experiments.stage2 import DataSpec, collect_one
    doc = {"kind": "expert", "scenario": "1", "n_agents": 2}
    with pytest.raises(ValueError, match="not the shipped file"):
        collect_one("shipped:madac_s1_n2.safetensors", "madac", "madac:shipped:madac_s1_n2.safetensors@000000000000",
                    doc, str(tmp_path / "d.npz"), 1)
    with pytest.raises(ValueError, match="missing or not the shipped file"):
        collect_one("shipped:madac_s9_n2.safetensors", "madac", "madac:shipped:madac_s9_n2.safetensors@0",
                    doc, str(tmp_path / "d.npz"), 1)
    assert not (tmp_path / "d.npz").exists() and DataSpec(**doc).name == "expert_s1_n2"


def test_a_sub_optimal_dataset_is_recorded_with_the_shipped_sac_ctde_policy_where_one_ships(tmp_path, monkeypatch):
    import dataclasses
    import shutil

    import fisher.learn.pretrained as shipped_files
    from fisher.experiments.stage2 import collect_one
    from fisher.learn.buffers import ObservationScaler
    from fisher.learn.policy import load_policy, save_policy
    from fisher.learn.runfiles import file_digest
    # A stand-in shipped folder: the real MADAC files, and a SAC+CTDE policy for scenario 1 at N = 2 (the MADAC
    # weights under SAC+CTDE's name: what is tested is which file records which dataset, not its quality).
    folder = tmp_path / "pretrained"
    folder.mkdir()
    for name in ("madac_s1_n2", "madac_s4_n2"):
        shutil.copy(shipped_files.pretrained_path("madac", name[7], 2), folder / f"{name}.safetensors")
    madac = load_policy(folder / "madac_s1_n2.safetensors")
    scaler = ObservationScaler(madac.scaler.mean, madac.scaler.std)
    meta = {k: madac.meta[k] for k in ("n_agents", "obs_dim", "hidden", "layers")}
    save_policy(folder / "sac-ctde_s1_n2.safetensors", madac.actor, scaler, dict(meta, algorithm="sac-ctde"))
    save_policy(folder / "sac-ctde_s4_n2.safetensors", madac.actor, scaler, dict(meta, algorithm="madac"))
    monkeypatch.setattr(shipped_files, "pretrained_folder", lambda: folder)
    # A file shipped after the plan was made does not change the source of a dataset it planned a run for.
    (folder / "sac-ctde_s1_n2.safetensors").rename(folder / "later")
    before = plan("datasets", quick=True, shipped_sources=True)
    (folder / "later").rename(folder / "sac-ctde_s1_n2.safetensors")
    early = next(d for d in before.datasets if (d.kind, d.scenario) == ("sub-optimal", "1"))
    assert before.shipped(early) is None and before.expert_label(early).startswith("sac-ctde:sac-ctde_cooperative_s1")

    p = plan("datasets", quick=True, shipped_sources=True)
    assert not p.sources  # every dataset of the quick grid has a shipped source here
    sub = next(d for d in p.datasets if (d.kind, d.scenario) == ("sub-optimal", "1"))
    shipped = folder / "sac-ctde_s1_n2.safetensors"
    assert p.shipped(sub) == shipped and p.source_task(tmp_path, sub) == f"shipped:{shipped.name}"
    label = p.expert_label(sub)
    assert label == f"sac-ctde:shipped:{shipped.name}@{file_digest(shipped)[:12]}"
    path = tmp_path / "sub.npz"
    collect_one(p.source_task(tmp_path, sub), "sac-ctde", label, dataclasses.asdict(sub), str(path), 1)
    rec = load_dataset(path).episodes[0]
    assert load_dataset(path).metadata["expert"] == label
    policy = load_policy(shipped)
    for k in (0, rec.n_steps - 1):
        np.testing.assert_allclose(rec.actions[k], policy.act(rec.extras["observations"][k]), atol=1e-5)
    # A file whose policy is of another algorithm than the dataset's source is refused, with nothing written.
    wrong = next(d for d in p.datasets if (d.kind, d.scenario) == ("sub-optimal", "4"))
    with pytest.raises(ValueError, match="a madac policy, not the sac-ctde source of sub-optimal_s4_n2"):
        collect_one(p.source_task(tmp_path, wrong), "sac-ctde", p.expert_label(wrong), dataclasses.asdict(wrong),
                    str(tmp_path / "wrong.npz"), 1)
    assert not (tmp_path / "wrong.npz").exists()


def test_two_local_workers_give_the_one_worker_fig9(quick_stage2, tmp_path):
    """Stage 2 on the process pool: source runs, datasets, the offline run and the evaluations as
    tasks of two worker processes reach the CSV that one process wrote (the fixture's, fig9)."""
    out, _ = quick_stage2
    pool = tmp_path / "pool"
    pool.mkdir()
    # The demonstrations and the normalised reward's references are made in this process before any
    # task, on one worker or many: the fixture's serve (they took half of this test's time).
    shutil.copytree(out / "demos", pool / "demos")
    shutil.copy(out / "references.json", pool)
    run_experiment("fig9", pool, quick=True, workers=2, progress=False)
    assert _read(pool / "fig9.csv") == _read(out / "fig9.csv")
    assert {p.name for p in (pool / "runs").iterdir()} >= {"madac_s2-cw_n2_seed0", "madac_s2-ccw_n2_seed0"}


def test_the_safety_filter_option_is_refused_where_there_is_no_fisher_row_to_filter(tmp_path, capsys):
    for figure, says in (("fig6", "--safety-filter: an option of table2 and table3"),
                         ("fig8", "safety_filter must be True or False"),
                         ("datasets", "safety_filter must be True or False")):
        assert main(["reproduce", figure, "--quick", "--out", str(tmp_path / figure), "--safety-filter"]) == 2
        assert says in capsys.readouterr().err and not (tmp_path / figure).exists()


def test_dagger_iterations_chain_each_model_to_the_last_and_are_refused_elsewhere(capsys, tmp_path):
    from fisher.experiments.stage2 import (DAGGER_SEED, DAGGER_SEED_STRIDE, DATASET_SEED, EVAL_SEED, MAX_DAGGER,
                                           dagger_episodes, dagger_identity, dataset_episodes)
    t2, t2d = plan("table2", agents=[2], seeds=[1]), plan("table2", agents=[2], seeds=[1], dagger=2)
    assert {e.name for e in t2.evals} < {e.name for e in t2d.evals} and t2.offline[0] == t2d.offline[0]
    runs = [o for o in t2d.offline if o.algorithm == "maigdt"]
    assert [o.dagger for o in runs] == [0, 1, 2] and len({o.name for o in runs}) == 3
    assert all(o.data == runs[0].data for o in runs)  # the same expert data; the relabelled files come on top
    assert runs[2].dagger_datasets() == [f"dagger{j}_{runs[0].name}.npz" for j in (1, 2)]
    # Iteration j's episodes are driven (and labelled) by iteration j - 1's model, on layouts of their own.
    which = [dagger_identity(r, quick=False, driver_digest=f"{j}" * 64) for j, r in enumerate(runs[1:])]
    assert [w["expert"].split(" ")[0] for w in which] == [f"maigdt:{runs[0].name}@{'0' * 12}",
                                                          f"maigdt:{runs[1].name}@{'1' * 12}"]
    second = DAGGER_SEED + DAGGER_SEED_STRIDE
    assert [w["seeds"] for w in which] == [range(DAGGER_SEED, DAGGER_SEED + 20), range(second, second + 20)]
    with pytest.raises(ValueError, match="no DAgger iteration"):
        dagger_identity(runs[0], quick=False, driver_digest="0" * 64)
    # Every iteration's layouts lie between the datasets' and the evaluations' seeds, apart from each other.
    for quick in (False, True):
        assert DATASET_SEED + dataset_episodes(quick) <= DAGGER_SEED and dagger_episodes(quick) <= DAGGER_SEED_STRIDE
        assert DAGGER_SEED + DAGGER_SEED_STRIDE * (MAX_DAGGER - 1) + dagger_episodes(quick) <= EVAL_SEED
    dagger_rows = [e for e in t2d.evals if e.label == DaggerChain().row_label(2) == "FISHER + DAgger (K = 2)"]
    assert {e.policy for e in dagger_rows} == {f"offline:{runs[2].name}"}  # only the last iteration is a row
    assert {e.condition for e in dagger_rows} == {"nominal", "ekf", "current-2x"}
    t3d = plan("table3", agents=[2], seeds=[1], dagger=2)
    assert {o.name for o in t3d.offline} == {o.name for o in runs}  # table3 evaluates table2's models
    assert {(e.scenario, e.demo) for e in t3d.evals if e.label == DaggerChain().row_label(2)} == {("G1", "choice"),
                                                                                       ("G2", "choice")}
    for kwargs, says in ((dict(experiment="fig8", dagger=1), "dagger: an option of table2 and table3"),
                         (dict(experiment="table2", dagger=6), r"dagger must be an integer in \[0, 5\]"),
                         (dict(experiment="table2", dagger=True), "dagger must be an integer"),
                         (dict(experiment="table2", dagger=1, algorithms=["sac-ctde"]), "trains none")):
        with pytest.raises(ValueError, match=says):
            plan(**kwargs)
    for figure, says in (("fig6", "--dagger: an option of table2 and table3"),
                         ("fig9", "dagger: an option of table2 and table3")):
        assert main(["reproduce", figure, "--quick", "--out", str(tmp_path / figure), "--dagger", "1"]) == 2
        assert says in capsys.readouterr().err and not (tmp_path / figure).exists()
    with pytest.raises(SystemExit):
        main(["reproduce", "table2", "--quick", "--out", str(tmp_path / "t2"), "--dagger", "6"])
    assert "--dagger must be an integer in [0, 6)" in capsys.readouterr().err and not (tmp_path / "t2").exists()


def test_fine_tuned_dagger_iterations_chain_apart_from_the_fresh_ones(capsys, tmp_path):
    """--dagger-steps: each iteration starts from the previous iteration's model; the chain shares
    only the model without DAgger and its first relabelled file with the chain trained afresh."""
    from fisher.experiments.stage2 import dagger_identity, init_file, run_steps
    fresh = [o for o in plan("table2", agents=[2], seeds=[1], dagger=2).offline if o.algorithm == "maigdt"]
    p = plan("table2", agents=[2], seeds=[1], dagger=2, dagger_steps=3000)
    tuned = [o for o in p.offline if o.algorithm == "maigdt"]
    assert tuned[0] == fresh[0] and tuned[0].chain.steps == 0
    assert [o.name for o in tuned[1:]] == [fresh[k].name.replace(f"_dagger{k}", f"_dagger{k}ft3000") for k in (1, 2)]
    assert tuned[1].driver == tuned[0] and tuned[2].driver == tuned[1]
    assert tuned[2].dagger_datasets() == [fresh[2].dagger_datasets()[0], f"dagger2ft3000_{fresh[0].name}.npz"]
    assert dagger_identity(tuned[2], False, "a" * 64)["expert"].startswith(f"maigdt:{tuned[1].name}@")
    assert [run_steps(o, p.steps) for o in tuned] == [20000, 3000, 3000]
    assert init_file(tuned[0], tmp_path) is None and init_file(fresh[1], tmp_path) is None
    assert init_file(tuned[2], tmp_path) == tmp_path / "runs" / tuned[1].name / "policy.safetensors"
    rows = {e.label for e in p.evals}
    label = DaggerChain(3000).row_label(2)
    assert label == "FISHER + DAgger (K = 2, fine-tuned 3000 steps)" and label in rows
    assert DaggerChain().row_label(2) not in rows
    for kwargs, says in ((dict(dagger_steps=100), "give dagger >= 1 with it"),
                         (dict(dagger=1, dagger_steps=-1), r"dagger_steps must be an integer in \[0, 1e8\]"),
                         (dict(dagger=1, dagger_steps=2.5), "dagger_steps must be an integer")):
        with pytest.raises(ValueError, match=says):
            plan("table2", **kwargs)
    assert main(["reproduce", "table2", "--quick", "--out", str(tmp_path / "t"), "--dagger-steps", "10"]) == 2
    assert "give dagger >= 1" in capsys.readouterr().err and not (tmp_path / "t").exists()
    assert main(["reproduce", "fig6", "--quick", "--out", str(tmp_path / "f"), "--dagger-steps", "10"]) == 2
    assert "--dagger-steps: an option of table2 and table3" in capsys.readouterr().err


def test_correction_weighted_dagger_iterations_chain_apart_and_reach_the_sampler(capsys, tmp_path):
    """--dagger-correction-weight W: its own chain of runs and relabelled files (sharing the model
    without DAgger and the first relabelled file), the weight in every iteration's learner config."""
    from fisher.experiments.stage2 import _offline_configs
    tuned = [o for o in plan("table2", agents=[2], seeds=[1], dagger=2, dagger_steps=3000).offline
             if o.algorithm == "maigdt"]
    p = plan("table2", agents=[2], seeds=[1], dagger=2, dagger_steps=3000, dagger_correction_weight=5)
    weighted = [o for o in p.offline if o.algorithm == "maigdt"]
    assert weighted[0] == tuned[0] and weighted[0].chain.correction_weight == 1.0
    assert [o.name for o in weighted[1:]] == [tuned[k].name + "cw5" for k in (1, 2)]
    assert weighted[1].driver == tuned[0] and weighted[2].driver == weighted[1]
    assert weighted[2].dagger_datasets() == [tuned[2].dagger_datasets()[0], f"dagger2ft3000cw5_{tuned[0].name}.npz"]
    assert [_offline_configs(o, False, None)[0].correction_weight for o in weighted] == [1.0, 5.0, 5.0]
    label = DaggerChain(3000, 5.0).row_label(2)
    assert label == "FISHER + DAgger (K = 2, fine-tuned 3000 steps, corrections x 5)"
    assert label in {e.label for e in p.evals}
    with pytest.raises(ValueError, match=r"chain \{'correction_weight': 5\.0\} holds settings of DAgger"):
        dataclasses.replace(tuned[0], chain=DaggerChain(correction_weight=5.0))  # no DAgger, no corrections
    for kwargs, says in ((dict(dagger_correction_weight=5), "give dagger >= 1 with it"),
                         (dict(dagger=1, dagger_correction_weight=0.5),
                          r"dagger_correction_weight must be a number in \[1, 1000\)")):
        with pytest.raises(ValueError, match=says):
            plan("table2", **kwargs)
    assert main(["reproduce", "table2", "--quick", "--out", str(tmp_path / "t"), "--dagger-correction-weight",
                 "3"]) == 2
    assert "give dagger >= 1" in capsys.readouterr().err and not (tmp_path / "t").exists()
    assert main(["reproduce", "fig6", "--quick", "--out", str(tmp_path / "f"), "--dagger-correction-weight",
                 "3"]) == 2
    assert "--dagger-correction-weight: an option of table2 and table3" in capsys.readouterr().err


def test_dagger_label_spacing_chains_apart_from_its_first_file_and_reaches_the_labeller(capsys, tmp_path):
    """--dagger-label-separation D: the labelling filter keeps the AUVs D m apart, so every iteration's
    file (the first one too) and run is its own; the model without DAgger is shared."""
    from fisher.experiments.stage2 import dagger_identity, dagger_labeller
    from fisher.experts.pursuit import PursuitPolicy
    tuned = [o for o in plan("table2", agents=[2], seeds=[1], dagger=2, dagger_steps=3000).offline
             if o.algorithm == "maigdt"]
    p = plan("table2", agents=[2], seeds=[1], dagger=2, dagger_steps=3000, dagger_label_separation_m=8)
    spaced = [o for o in p.offline if o.algorithm == "maigdt"]
    assert spaced[0] == tuned[0] and spaced[0].chain.label_separation_m == 3.0
    assert [o.name for o in spaced[1:]] == [tuned[k].name + "sep8" for k in (1, 2)]
    assert spaced[1].driver == tuned[0] and spaced[2].driver == spaced[1]
    assert spaced[2].dagger_datasets() == [f"dagger1sep8_{tuned[0].name}.npz", f"dagger2ft3000sep8_{tuned[0].name}.npz"]
    assert [dagger_labeller(o, PursuitPolicy).config.separation_m for o in (tuned[1], spaced[1])] == [3.0, 8.0]
    # The files record their labeller: one of the filter's default spacing is not this chain's.
    ids = [dagger_identity(o, quick=False, driver_digest="0" * 64)["expert"] for o in (tuned[1], spaced[1])]
    assert ids[0].endswith(f"labelled by cbf:maigdt:{tuned[0].name}")
    assert ids[1].endswith(f"labelled by cbf (separation 8 m):maigdt:{tuned[0].name}")
    label = DaggerChain(3000, 1.0, 8.0).row_label(2)
    assert label == "FISHER + DAgger (K = 2, fine-tuned 3000 steps, labels keep 8 m apart)"
    assert label in {e.label for e in p.evals}
    with pytest.raises(ValueError, match=r"chain \{'label_separation_m': 8\.0\} holds settings of DAgger"):
        dataclasses.replace(tuned[0], chain=DaggerChain(label_separation_m=8.0))  # no DAgger, no labels
    for kwargs, says in ((dict(dagger_label_separation_m=8), "give dagger >= 1 with it"),
                         (dict(dagger=1, dagger_label_separation_m=0.5),
                          r"dagger_label_separation_m must be a number of metres in \[1, 30\)")):
        with pytest.raises(ValueError, match=says):
            plan("table2", **kwargs)
    t = str(tmp_path / "t")
    assert main(["reproduce", "table2", "--quick", "--out", t, "--dagger-label-separation", "8"]) == 2
    assert "give dagger >= 1" in capsys.readouterr().err
    assert main(["reproduce", "fig6", "--quick", "--out", t, "--dagger-label-separation", "8"]) == 2
    assert "--dagger-label-separation: an option of table2 and table3" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's own refusal of a value out of range
        main(["reproduce", "table2", "--quick", "--out", t, "--dagger", "1", "--dagger-label-separation", "40"])
    assert "--dagger-label-separation must be a number in [1.0, 30.0)" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_dagger_apf_labeller_chains_apart_and_labels_with_the_apf_on_the_state(capsys, tmp_path):
    """--dagger-labeller apf-feedback: the APF's field on the visited state labels, through the filter, so its
    files and runs are their own from the first iteration on, and the files say so."""
    from fisher.experiments.stage2 import dagger_identity, dagger_labeller
    from fisher.experts.apf_feedback import APFFeedbackPolicy
    from fisher.experts.pursuit import PursuitPolicy
    own = [o for o in plan("table3", agents=[3], seeds=[0], dagger=2, dagger_steps=3000).offline]
    p = plan("table3", agents=[3], seeds=[0], dagger=2, dagger_steps=3000, dagger_labeller="apf-feedback",
             dagger_label_separation_m=8)
    apf = list(p.offline)
    assert apf[0] == own[0] and p.chain.labeller == "apf-feedback"
    assert [o.name for o in apf[1:]] == [own[k].name + "sep8apffb" for k in (1, 2)]
    assert apf[2].dagger_datasets() == [f"dagger1sep8apffb_{own[0].name}.npz",
                                        f"dagger2ft3000sep8apffb_{own[0].name}.npz"]
    labeller = dagger_labeller(apf[1], lambda: pytest.fail("the driving model is not loaded to label"))
    assert isinstance(labeller.policy, APFFeedbackPolicy) and labeller.config.separation_m == 8.0
    assert isinstance(dagger_labeller(own[1], PursuitPolicy).policy, PursuitPolicy)  # "self": the given model
    ident = dagger_identity(apf[1], quick=False, driver_digest="0" * 64)["expert"]
    assert ident.endswith("labelled by cbf (separation 8 m):apf-feedback") and own[0].name in ident
    label = DaggerChain(3000, 1.0, 8.0, "apf-feedback").row_label(2)
    assert label == "FISHER + DAgger (K = 2, fine-tuned 3000 steps, labels keep 8 m apart, labelled by apf-feedback)"
    assert label in {e.label for e in p.evals}
    from fisher.experiments.stage2_outputs import _dagger_note
    assert "labelled with the action of apf-feedback" in _dagger_note(p)
    assert "the same model's action" in _dagger_note(plan("table3", agents=[3], seeds=[0], dagger=1))
    with pytest.raises(ValueError, match=r"chain \{'labeller': 'apf-feedback'\} holds settings of DAgger"):
        dataclasses.replace(own[0], chain=DaggerChain(labeller="apf-feedback"))  # no DAgger, no labels
    for kwargs, says in ((dict(dagger_labeller="apf-feedback"), "give dagger >= 1 with it"),
                         (dict(dagger=1, dagger_labeller="apf"),
                          r"dagger_labeller must be one of \['self', 'apf-feedback'\]")):
        with pytest.raises(ValueError, match=says):
            plan("table2", **kwargs)
    t = str(tmp_path / "t")
    assert main(["reproduce", "table2", "--quick", "--out", t, "--dagger-labeller", "apf-feedback"]) == 2
    assert "give dagger >= 1" in capsys.readouterr().err
    assert main(["reproduce", "fig6", "--quick", "--out", t, "--dagger-labeller", "apf-feedback"]) == 2
    assert "--dagger-labeller: an option of table2 and table3" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse's own refusal of another labeller
        main(["reproduce", "table2", "--quick", "--out", t, "--dagger", "1", "--dagger-labeller", "apf"])
    assert "invalid choice: 'apf'" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_dagger_iterations_relabel_each_models_episodes_and_train_on_them(quick_stage2, tmp_path, monkeypatch,
                                                                           capsys):
    import shutil

    import fisher.experts.safety
    from fisher.experiments.stage2 import dagger_identity
    from fisher.learn.maigdt import load_maigdt_policy
    from fisher.learn.offline import resume_info
    from fisher.learn.policy import POLICY_FILE
    from fisher.learn.runfiles import file_digest

    class HalvingFilter:  # stands in for the CBF filter, so that every label shows where it came from
        def __init__(self, policy, config=None):  # the labeller's config is given, the evaluations' not
            self.policy = policy
            assert config is None or config.separation_m == 3.0  # no --dagger-label-separation: the filter's own

        def reset(self, env):
            self.policy.reset(env)

        def act(self, obs, world):
            return 0.5 * np.asarray(self.policy.act(obs, world))

    def check_iteration(k, driver):
        """Iteration k's file: on its layouts, driven by the policy file ``driver``, labelled by its filtered
        copy, with the demonstration the driver read."""
        ds = load_dataset(files[k - 1])
        which = dagger_identity(runs[k], quick=True, driver_digest=file_digest(driver))
        assert [r.seed for r in ds.episodes] == list(which["seeds"]) and ds.metadata["expert"] == which["expert"]
        rec = ds.episodes[0]
        labels, applied = rec.actions, rec.extras["applied_action"]
        assert labels.shape == applied.shape and np.all((labels >= [0.0, -1.0]) & (labels <= [2.4, 1.0]))  # the box
        # A second copy of the same model, fed the same history, whose every action the stand-in filter halves.
        np.testing.assert_allclose(labels, 0.5 * applied, atol=1e-6)
        # Replayed on the episode's observations the driver gives the applied actions; the other models do not.
        obs, steps = rec.extras["observations"], min(6, len(applied))
        for path in [driver] + [out / "runs" / o.name / POLICY_FILE for o in runs]:
            pol = load_maigdt_policy(path)
            pol.reset(None)
            acts = np.array([pol.act(obs[t]) for t in range(steps)])
            assert np.allclose(acts, applied[:steps], atol=1e-5) == (file_digest(path) == file_digest(driver))
            if file_digest(path) == file_digest(driver):
                np.testing.assert_array_equal(rec.extras["hindsight_observations"], pol.demo)

    monkeypatch.setattr(fisher.experts.safety, "SafetyFilter", HalvingFilter)  # the task runs in this process
    out = tmp_path / "stage2"  # a copy: the module's folder keeps the tables the other tests read
    shutil.copytree(quick_stage2[0], out)
    before = {p.name: p.stat().st_mtime_ns for p in (out / "evals").glob("*.json")}
    result = run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], safety_filter=True,
                            dagger=2)
    runs = list(result["plan"].offline)
    assert [o.dagger for o in runs] == [0, 1, 2]
    # The first model and its evaluations are the folder's, not made again.
    assert all((out / "evals" / name).stat().st_mtime_ns == t for name, t in before.items())
    files = [out / "datasets" / f for f in runs[2].dagger_datasets()]
    for k in (1, 2):
        check_iteration(k, out / "runs" / runs[k - 1].name / POLICY_FILE)
        # Iteration k's run trained on the expert datasets and on the relabelled files 1 .. k.
        digests = [d["sha256"] for d in resume_info(out / "runs" / runs[k].name)["datasets"]]
        assert digests == [file_digest(out / "datasets" / f"{d.name}.npz") for d in runs[k].data] + \
            [file_digest(f) for f in files[:k]]
    t2 = _read(out / "table2.csv")
    labelled = {(r["condition"], r["label"]) for r in t2}
    assert {(c, lab) for c in ("nominal", "ekf", "current-2x")
            for lab in (DaggerChain().row_label(2), f"{DaggerChain().row_label(2)} + CBF filter")} <= labelled
    assert not any(lab == DaggerChain().row_label(1) for _, lab in labelled)  # only the last iteration is a row
    assert "FISHER + DAgger (K = 2; not in the paper)" in (out / "table2.md").read_text()
    stamps = {p: p.stat().st_mtime_ns for p in [*files, *(out / "runs" / runs[2].name).iterdir()]}
    run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], safety_filter=True, dagger=2)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # continued: nothing redone
    # A table without --dagger says which rows it leaves out.
    capsys.readouterr()
    assert main(["reproduce", "table2", "--quick", "--out", str(out), "--report"]) == 0
    assert "DAgger iterations of these models up to K = 2" in capsys.readouterr().err
    assert main(["reproduce", "table2", "--quick", "--out", str(out), "--report", "--dagger", "2"]) == 0
    assert "DAgger iterations" not in capsys.readouterr().err
    # Iteration 2's driver changed since its episodes were recorded (here: given the first model's weights).
    # Its episodes are recorded again by the new driver, and iteration 2's finished run, trained on the old
    # ones, is refused rather than read back as the result of the new data.
    shutil.copyfile(out / "runs" / runs[0].name / POLICY_FILE, out / "runs" / runs[1].name / POLICY_FILE)
    with pytest.raises(ValueError, match="trained on other data"):
        run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], dagger=2)
    assert files[0].stat().st_mtime_ns == stamps[files[0]] and files[1].stat().st_mtime_ns != stamps[files[1]]
    check_iteration(2, out / "runs" / runs[1].name / POLICY_FILE)


def test_fine_tuned_dagger_iterations_start_from_their_drivers(quick_stage2, tmp_path):
    import shutil

    from fisher.learn.offline import resume_info
    from fisher.learn.policy import POLICY_FILE
    from fisher.learn.runfiles import file_digest
    out = tmp_path / "stage2"
    shutil.copytree(quick_stage2[0], out)
    result = run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], dagger=2,
                            dagger_steps=10)
    runs = list(result["plan"].offline)
    assert [o.chain.steps for o in runs] == [0, 10, 10]
    for k in (1, 2):  # each iteration began at its driver's policy file and took its own budget
        meta = resume_info(out / "runs" / runs[k].name)
        assert meta["derived"]["init"]["sha256"] == file_digest(out / "runs" / runs[k - 1].name / POLICY_FILE)
        assert meta["counters"]["steps"] == 10 and [r["step"] for r in result["offline"][runs[k].name]][-1] == 10
        assert len(meta["datasets"]) == len(runs[k].data) + k
    assert [f.name for f in sorted((out / "datasets").glob("dagger*"))] == runs[2].dagger_datasets()
    t2 = _read(out / "table2.csv")
    assert {r["label"] for r in t2 if "DAgger" in r["label"]} == {DaggerChain(10).row_label(2)}
    assert "fine-tuned for 10 gradient steps" in (out / "table2.md").read_text()
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs" / runs[2].name).iterdir()}
    run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], dagger=2, dagger_steps=10)
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # read back, not trained again
    # What a table shows is found on disk alone (the report's path), and the chain's later iterations
    # are noted where a table of fewer leaves them out.
    from fisher.experiments.stage2 import completed, in_folder, unshown_dagger
    full = in_folder(plan("table2", quick=True, dagger=2, dagger_steps=10), out.resolve())
    shown = completed(out.resolve(), full, {"offline": {}, "evals": {}})
    assert {o.name for o in runs} <= set(shown["offline"])
    assert any(e.label == DaggerChain(10).row_label(2) for e in shown["plan"].evals)
    assert unshown_dagger(out, plan("table2", quick=True, dagger=1, dagger_steps=10)) == 2
    assert unshown_dagger(out, plan("table2", quick=True, dagger=1)) == 0  # no fresh chain here


def test_an_evaluation_is_redone_when_its_policy_file_changed(quick_stage2, tmp_path):
    """Cached evaluations carry the digest of the policy file they ran: a model retrained since (here,
    another run's weights in its place) is evaluated again, in the tables too; an expert's row is kept."""
    import shutil

    import torch

    from fisher.experiments.stage2 import EvalSpec, cached_eval, completed, evaluate_one
    from fisher.learn.maigdt import load_maigdt, save_maigdt
    from fisher.learn.policy import POLICY_FILE
    from fisher.learn.runfiles import file_digest
    out = tmp_path / "stage2"
    shutil.copytree(quick_stage2[0], out)
    p = quick_stage2[1]["table2"]["plan"]
    fisher = next(e for e in p.evals if e.label == "FISHER" and e.condition == "nominal")
    expert = next(e for e in p.evals if e.label == "APF")
    policy = out / "runs" / fisher.policy.split(":")[1] / POLICY_FILE
    doc = cached_eval(fisher, out)
    assert doc is not None and doc["policy_sha256"] == file_digest(policy)
    model, demo = load_maigdt(policy)  # "retrained": the same model with one weight moved
    with torch.no_grad():
        next(model.parameters()).add_(0.1)
    save_maigdt(policy, model, demo)
    assert cached_eval(fisher, out) is None and cached_eval(expert, out) is not None
    table = completed(out, p, {"offline": {}, "evals": {}})
    assert fisher.name not in table["evals"] and expert.name in table["evals"]
    again = evaluate_one(dataclasses.asdict(fisher), str(out))
    assert again["policy_sha256"] == file_digest(policy) != doc["policy_sha256"]
    assert cached_eval(fisher, out) == again
    assert isinstance(EvalSpec(**again["spec"]), EvalSpec)


def test_pooled_tables_of_disjoint_seeds_equal_the_table_of_all_seeds():
    from fisher.eval.metrics import METRIC_KEYS
    from fisher.experiments.stage2_outputs import controller_rows, pool_rows
    rng = np.random.default_rng(3)

    def doc(label, seed, n_episodes=3):
        eps = [dict({k: float(rng.normal(10, 2)) for k in METRIC_KEYS}, ending="time_limit" if rng.random() < 0.6
                    else "collision") for _ in range(n_episodes)]
        return {"spec": {"condition": "nominal", "n_agents": 3, "label": label, "seed": seed}, "episodes": eps}
    expert = doc("APF", None, 5)
    learners = {s: doc("FISHER", s) for s in range(3)}
    keys = ("condition", "n_agents", "label")
    whole = {r["label"]: r for r in controller_rows([expert, *learners.values()], keys)}
    part_a = controller_rows([expert, learners[0], learners[1]], keys)
    part_b = controller_rows([expert, learners[2]], keys)
    pooled = {r["label"]: r for r in pool_rows([part_a, part_b], keys)}
    assert pooled.keys() == whole.keys()
    for label in whole:
        for k, v in whole[label].items():
            assert pooled[label][k] == (v if isinstance(v, str) else pytest.approx(v, rel=1e-12, abs=1e-12)), k
    assert pooled["FISHER"]["seeds"] == 3 and pooled["FISHER"]["episodes"] == 9
    assert pooled["FISHER"]["training_seeds"] == "0 1 2" and pooled["APF"]["training_seeds"] == ""
    with pytest.raises(ValueError, match="training seed.s. 1 in more than one table"):  # seed 1 twice
        pool_rows([part_a, controller_rows([expert, learners[1]], keys)], keys)
    # A pooled std is not the two parts' std averaged: the parts' means differ.
    assert pooled["FISHER"]["min_distance_mean_sd"] != pytest.approx(
        (2 * part_a[1]["min_distance_mean_sd"] + part_b[1]["min_distance_mean_sd"]) / 3)
    other = controller_rows([doc("APF", None, 5), learners[2]], keys)  # another expert run: refused
    with pytest.raises(ValueError, match="expert's episodes differ"):
        pool_rows([part_a, other], keys)


def test_dagger_layouts_of_several_scenarios_get_a_file_each_conditioned_on_their_demonstration(quick_stage2,
                                                                                               tmp_path, capsys):
    """--dagger-scenarios: an iteration's episodes are shared out over the training scenarios' layouts, one
    file each, its seeds cut into blocks; each episode's driver reads its scenario's first APF demonstration,
    and the run trains on every file."""
    from fisher.experiments.stage2 import _demo_file, dagger_identity
    from fisher.learn.maigdt import demonstration_observations, load_maigdt
    from fisher.learn.offline import resume_info
    from fisher.learn.policy import POLICY_FILE
    p = plan("table2", agents=[3], seeds=[0], dagger=2, dagger_steps=3000, dagger_scenarios=("5", "1", "4", "2", "3"))
    base, k1, k2 = p.offline
    assert p.chain.scenarios == k2.chain.scenarios == TRAIN_SCENARIOS and base.chain.scenarios == ()
    assert k1.name.endswith("_dagger1ft3000on1+2+3+4+5")
    assert k2.dagger_datasets() == [f"dagger{j}{'ft3000' if j > 1 else ''}on1+2+3+4+5_{base.name}_s{s}.npz"
                                    for j in (1, 2) for s in TRAIN_SCENARIOS]
    blocks = [dagger_identity(k2, quick=False, driver_digest="0" * 64, layout=s) for s in TRAIN_SCENARIOS]
    assert [b["scenario"] for b in blocks] == list(TRAIN_SCENARIOS)
    assert [s for b in blocks for s in b["seeds"]] == list(range(320_000, 320_020))  # iteration 2's 20, in blocks of 4
    assert {lab for lab in (e.label for e in p.evals) if "DAgger" in lab} == {
        DaggerChain(3000, scenarios=TRAIN_SCENARIOS).row_label(2)}
    assert DaggerChain(3000, scenarios=TRAIN_SCENARIOS).row_label(2).endswith("on layouts of scenarios 1+2+3+4+5)")
    # Scenario 4's layouts alone are the default, named and filed as before.
    assert plan("table2", agents=[3], seeds=[0], dagger=1, dagger_scenarios=["4"]).offline == \
        plan("table2", agents=[3], seeds=[0], dagger=1).offline
    for bad, says in ((dict(dagger=1, dagger_scenarios=("1", "6")), "distinct scenarios of"),
                      (dict(dagger=1, dagger_scenarios=("1", "1")), "distinct scenarios of"),
                      (dict(dagger_scenarios=("1", "4")), "give dagger >= 1")):
        with pytest.raises(ValueError, match=says):
            plan("table2", **bad)

    out = tmp_path / "stage2"
    shutil.copytree(quick_stage2[0], out)
    result = run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], dagger=1,
                            dagger_scenarios=("1", "4"))
    base, k1 = result["plan"].offline
    files = [out / "datasets" / f for f in k1.dagger_datasets()]
    demos = {"1": demonstration_observations(load_dataset(_demo_file(out, "1", 2)).episodes[0]),
             "4": load_maigdt(out / "runs" / base.name / POLICY_FILE)[1]}  # the run's own: what it carries
    for f, scen in zip(files, ("1", "4")):
        data = load_dataset(f)
        assert data.metadata["scenario"] == scen and len(data.episodes) == 1
        rec = data.episodes[0]
        np.testing.assert_array_equal(rec.extras["hindsight_observations"], demos[scen])
        # The labeller (the model itself) read the same demonstration: where the filter let its action
        # through, the label is the applied action.
        free = rec.extras["label_barriers"] == 0
        assert free.mean() > 0.5
        np.testing.assert_allclose(rec.actions[free], rec.extras["applied_action"][free], atol=1e-5)
    assert not np.array_equal(demos["1"], demos["4"])
    assert [d["path"] for d in resume_info(out / "runs" / k1.name)["datasets"]][-2:] == [str(f) for f in files]
    assert "layouts of scenarios 1, 4 (1, 1 in that order" in (out / "table2.md").read_text()
    # The command line reads the same chain: its table shows the row, and without the option it is another chain.
    row = f"| 2 | {DaggerChain(scenarios=('1', '4')).row_label(1)} |"
    (out / "table2.md").unlink()
    assert main(["reproduce", "table2", "--quick", "--out", str(out), "--report", "--dagger", "1",
                 "--dagger-scenarios", "4,1"]) == 0
    assert row in (out / "table2.md").read_text()
    assert main(["reproduce", "table2", "--quick", "--out", str(out), "--report", "--dagger", "1"]) == 0
    assert row not in (out / "table2.md").read_text()
    capsys.readouterr()


def test_dagger_drivers_read_the_demonstrations_of_other_scenarios_on_the_layouts(quick_stage2, tmp_path):
    """--dagger-demos: on scenario 4's layouts the driver reads another scenario's first APF
    demonstration (as Table III's models do on maps they were not shown); the file records it and
    the labeller, the model itself, read it too."""
    from fisher.experiments.stage2 import _demo_file
    from fisher.learn.maigdt import demonstration_observations
    out = tmp_path / "stage2"
    shutil.copytree(quick_stage2[0], out)
    result = run_experiment("table2", out, quick=True, progress=False, algorithms=["maigdt"], dagger=1,
                            dagger_demos=("1",))
    base, k1 = result["plan"].offline
    (f,) = [out / "datasets" / name for name in k1.dagger_datasets()]
    assert f.name.endswith("_d1.npz")
    data = load_dataset(f)
    assert data.metadata["scenario"] == "4" and "reading scenario 1's APF demonstration" in data.metadata["expert"]
    rec = data.episodes[0]
    np.testing.assert_array_equal(rec.extras["hindsight_observations"],
                                  demonstration_observations(load_dataset(_demo_file(out, "1", 2)).episodes[0]))
    free = rec.extras["label_barriers"] == 0
    assert free.mean() > 0.5
    np.testing.assert_allclose(rec.actions[free], rec.extras["applied_action"][free], atol=1e-5)
    md = (out / "table2.md").read_text()
    assert DaggerChain(demos=("1",)).row_label(1) in md and "reading the first APF demonstration of scenario 1" in md


def test_a_folder_whose_runs_the_options_do_not_name_is_pointed_out(tmp_path):
    """--report without the options the runs were made with would show the experts alone: the
    folder's runs of the plan's learners are listed then, and only then."""
    from fisher.experiments.stage2 import unmatched_runs
    p = plan("table2", quick=True)
    other = plan("table2", quick=True, history_weight=1.0, action_tokens=False)
    assert unmatched_runs(tmp_path, p) == []  # no runs folder
    (tmp_path / "runs" / other.offline[0].name).mkdir(parents=True)
    (tmp_path / "runs" / "sac-ctde_whatever").mkdir()
    assert unmatched_runs(tmp_path, p) == [other.offline[0].name]
    assert unmatched_runs(tmp_path, other) == []
    (tmp_path / "runs" / p.offline[0].name).mkdir()
    assert unmatched_runs(tmp_path, p) == []  # the plan's own runs are there: a table shows them

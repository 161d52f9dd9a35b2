"""fisher reproduce: the run grid, the CSV with every run, resumption, and the Ray backend."""
import csv
import importlib.util

import numpy as np
import pytest

from fisher.cli import main
from fisher.experiments.backends import check_backend
from fisher.experiments.folder import stamp_folder
from fisher.experiments.reproduce import _configs, folder_settings, plan, reproduce


def test_the_full_grids_are_the_papers():
    fig6 = plan("fig6")
    assert {(s.algorithm, s.n_agents, s.seed) for s in fig6} == {
        (a, n, seed) for a in ("madac", "maidac", "gail-ppo") for n in (2, 3, 4) for seed in (0, 1, 2)}
    assert len(fig6) == 27 and all(s.episodes == 120 and s.n_demos == 10 and s.scenario == "1" for s in fig6)
    fig7 = plan("fig7")
    assert [(s.algorithm, s.n_agents, s.n_demos) for s in fig7] == [("madac", 4, k) for k in (10, 4, 2, 1)]
    assert len({s.name for s in fig6}) == 27 and len({s.name for s in fig7}) == 4  # every run has its own folder
    # ... except fig7's run on all 10 demonstrations, which is fig6's MADAC run of N = 4, seed 0 (a shared
    # OUT folder trains it once); the others are named for their demonstrations.
    assert [s.name for s in fig7] == ["madac_s1_n4_seed0"] + [f"madac_s1_n4_seed0_demos{k}" for k in (4, 2, 1)]
    assert fig7[0].name in {s.name for s in fig6} and _configs(fig7[0]) == _configs(
        next(s for s in fig6 if s.name == fig7[0].name))
    assert {s.n_agents for s in plan("fig6", agents=[2, 4], seeds=[0])} == {2, 4}
    with pytest.raises(ValueError, match="agents must be a subset"):
        plan("fig6", agents=[5])
    with pytest.raises(ValueError, match="figure must be one of"):
        plan("fig9")
    with pytest.raises(ValueError, match="workers"):
        check_backend("local", 0, None)
    with pytest.raises(ValueError, match="address is for the ray backend"):
        check_backend("local", 2, "ray://x:10001")


def _read(path):
    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def quick_fig7(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig7")
    rows = reproduce("fig7", out, quick=True, progress=False)
    return out, rows


def test_quick_reproduction_writes_every_run_and_continues_without_retraining(quick_fig7):
    out, rows = quick_fig7
    table = _read(out / "fig7.csv")
    assert {(r["algorithm"], r["n_agents"], r["seed"], r["n_demos"]) for r in table} == {
        ("madac", "2", "0", "2"), ("madac", "2", "0", "1")}
    assert len(table) == len(rows) and all(float(r["episode"]) >= 1 for r in table)
    assert (out / "fig7.png").stat().st_size > 10_000
    # fig7.md: one row per (algorithm, N, demonstrations), its final value the mean of the runs' last rows.
    md = [line for line in (out / "fig7.md").read_text().splitlines() if line.startswith("| MADAC")]
    assert [line.split("|")[3].strip() for line in md] == ["2", "1"]
    for line in md:
        k = int(line.split("|")[3])
        last = max((r for r in rows if r["n_demos"] == k), key=lambda r: r["episode"])
        assert line.split("|")[6].strip() == f"{last['normalised_reward']:.2f} +- 0.00"
        late = sorted((r for r in rows if r["n_demos"] == k), key=lambda r: r["episode"])[-3:]
        assert line.split("|")[7].strip() == f"{np.mean([r['normalised_reward'] for r in late]):.2f} +- 0.00"
    ckpts = sorted((out / "runs").glob("*/checkpoint.safetensors"))
    assert len(ckpts) == 2
    stamps = [p.stat().st_mtime_ns for p in ckpts]
    again = reproduce("fig7", out, quick=True, progress=False)  # finished runs are read back, not redone
    assert [p.stat().st_mtime_ns for p in ckpts] == stamps
    assert _read(out / "fig7.csv") == table and len(again) == len(rows)


def test_cli_refuses_bad_input_before_any_work(tmp_path, capsys):
    cases = [(["--agents", "3", "--quick"], "agents must be a subset"),
             (["--address", "ray://h:1"], "address is for the ray backend"),
             (["--out", str(tmp_path / "missing" / "x")], "does not exist")]
    for extra, message in cases:
        argv = ["reproduce", "fig6", "--out", str(tmp_path / "r")] + extra
        if "--out" in extra:
            argv = ["reproduce", "fig6"] + extra
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is an optional extra (pip install -e .[ray])")
def test_the_ray_backend_gives_the_local_backends_csv(quick_fig7, tmp_path):
    out, _ = quick_fig7
    ray_out = tmp_path / "ray"
    ray_out.mkdir()
    # The same shared inputs (demonstrations, references), new run folders: the runs themselves go to Ray.
    for name in ("demos", "references.json"):
        src = out / name
        (ray_out / name).symlink_to(src, target_is_directory=src.is_dir())
    reproduce("fig7", ray_out, quick=True, backend="ray", progress=False)
    assert _read(ray_out / "fig7.csv") == _read(out / "fig7.csv")


def test_local_worker_processes_run_the_whole_quick_fig6_grid_into_one_csv(tmp_path):
    # --workers 2: the runs go to two spawned processes; the CSV gathers every (algorithm, N, seed) of
    # the grid, each run's rows as its own log.csv has them.
    rows = reproduce("fig6", tmp_path, quick=True, workers=2, progress=False)
    grid = plan("fig6", quick=True)
    table = _read(tmp_path / "fig6.csv")
    assert {(r["algorithm"], r["n_agents"], r["seed"]) for r in table} == {
        (s.algorithm, str(s.n_agents), str(s.seed)) for s in grid}
    assert len(table) == len(rows)
    for spec in grid:
        with open(tmp_path / "runs" / spec.name / "log.csv") as f:
            log = [float(r["normalised_reward"]) for r in csv.DictReader(f)]
        mine = [float(r["normalised_reward"]) for r in table
                if (r["algorithm"], r["n_agents"], r["seed"]) == (spec.algorithm, str(spec.n_agents), str(spec.seed))]
        assert mine == log and log, spec.name
    md = [line for line in (tmp_path / "fig6.md").read_text().splitlines() if line.startswith("| ")]
    assert {line.split("|")[1].strip() for line in md} >= {"MADAC", "MAIDAC", "GAIL+PPO"}


def test_an_interrupted_demonstrations_file_is_recorded_again(tmp_path):
    """record_dataset leaves a valid file of the episodes done so far; an experiment must not
    train on it as if it were the whole recording."""
    from fisher.data.dataset import load_dataset, record_dataset
    from fisher.experiments.reproduce import _demos
    from fisher.policies import make_policy
    from fisher.sim.env import make_env
    full = tmp_path / "demos" / "demos_1_n2_apf_2.npz"
    full.parent.mkdir()
    record_dataset(make_env("1", 2, sim="sim2", randomize=True), make_policy("apf"), [0], scenario="1",
                   expert="apf", randomize=True, path=full, progress=False)  # stopped after 1 of 2
    assert _demos(tmp_path, "1", 2, 2, 2) == full
    assert load_dataset(full).metadata["seeds"] == [0, 1]
    part = _demos(tmp_path, "1", 2, 1, 2)
    assert load_dataset(part).metadata["seeds"] == [0]
    stamp = full.stat().st_mtime_ns
    assert _demos(tmp_path, "1", 2, 2, 2) == full and full.stat().st_mtime_ns == stamp  # complete: kept


def test_the_outputs_show_every_finished_run_of_the_grid(quick_fig7):
    # A call for part of the grid writes the figure of all runs finished in the folder, by any call;
    # a run of other settings in a grid folder is never shown as the grid's.
    from fisher.experiments.reproduce import finished_elsewhere
    out, rows = quick_fig7
    names = [s.name for s in plan("fig7", quick=True)]
    both = finished_elsewhere(out, "fig7", True, None, 0, 0.0, done=set())
    assert sorted(map(repr, both)) == sorted(map(repr, rows))
    one = finished_elsewhere(out, "fig7", True, None, 0, 0.0, done={names[0]})
    assert {r["n_demos"] for r in one} == {1} and len(one) == sum(r["n_demos"] == 1 for r in rows)
    assert finished_elsewhere(out, "fig7", True, 3, 0, 0.0, done=set()) == []  # another budget: not these runs


def test_a_call_for_part_of_the_grid_writes_the_runs_another_call_finished(tmp_path):
    # Two calls, one seed each, into one folder: the second call's CSV, figure table and return
    # hold both seeds' runs, though it trained only one of them.
    first = reproduce("fig6", tmp_path, quick=True, progress=False, seeds=[0], algorithms=["gail-ppo"])
    assert {r["seed"] for r in first} == {0}
    second = reproduce("fig6", tmp_path, quick=True, progress=False, seeds=[1], algorithms=["gail-ppo"])
    assert {r["seed"] for r in second} == {0, 1}
    assert [r for r in second if r["seed"] == 0] == first  # read back as the first call wrote them
    assert {(r["algorithm"], r["seed"]) for r in _read(tmp_path / "fig6.csv")} == {("gail-ppo", "0"), ("gail-ppo", "1")}
    md = [line for line in (tmp_path / "fig6.md").read_text().splitlines() if line.startswith("| GAIL+PPO")]
    assert len(md) == 1 and md[0].split("|")[4].strip() == "0, 1"


def test_report_writes_the_outputs_of_the_finished_runs_and_trains_nothing(quick_fig7, tmp_path, capsys):
    from fisher.experiments.reproduce import report
    out, rows = quick_fig7
    table = _read(out / "fig7.csv")
    ckpts = sorted((out / "runs").glob("*/checkpoint.safetensors"))
    stamps = [p.stat().st_mtime_ns for p in ckpts]
    for name in ("fig7.csv", "fig7.md", "fig7.png"):
        (out / name).unlink()
    assert main(["reproduce", "fig7", "--out", str(out), "--quick", "--report"]) == 0
    assert _read(out / "fig7.csv") == table and (out / "fig7.png").is_file() and (out / "fig7.md").is_file()
    assert [p.stat().st_mtime_ns for p in ckpts] == stamps
    assert "| MADAC |" in capsys.readouterr().out
    # An experiment folder with nothing finished: nothing written.
    empty = tmp_path / "empty"
    empty.mkdir()
    stamp_folder(empty, folder_settings(True))
    assert report("fig7", empty, quick=True) == [] and sorted(p.name for p in empty.iterdir()) == ["experiment.json"]
    # Refused before any work: no experiment folder, a part of the grid, other settings.
    for argv, message in ((["--out", str(tmp_path / "none")], "not an experiment folder"),
                          (["--out", str(out), "--quick", "--agents", "2"], "--agents: not read with --report"),
                          (["--out", str(out), "--quick", "--steps", "5"], "--steps: not an option of fig7"),
                          (["--out", str(out)], "holds an experiment of other settings")):
        assert main(["reproduce", "fig7", "--report", *argv]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_the_summary_averages_each_runs_last_three_evaluations_in_episode_order():
    from fisher.experiments.stage1_outputs import summary
    curves = {0: [0.1, 0.2, 0.3, 0.4, 0.9], 1: [0.0, 0.5, 0.6, 0.7, 0.2]}
    rows = [dict(algorithm="madac", n_agents=4, n_demos=10, seed=s, episode=10 * (k + 1), normalised_reward=v,
                 wall_s=1.0) for s, vs in curves.items() for k, v in enumerate(vs)]
    rows = rows[::-1]  # in no particular order
    (s,) = summary(rows)
    late = [np.mean([0.3, 0.4, 0.9]), np.mean([0.6, 0.7, 0.2])]
    assert s["final_mean"] == pytest.approx(np.mean([0.9, 0.2]))
    assert s["late_mean"] == pytest.approx(np.mean(late)) and s["late_std"] == pytest.approx(np.std(late))
    assert s["curve_mean"] == pytest.approx(np.mean([np.mean(v) for v in curves.values()]))

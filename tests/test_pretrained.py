"""The policies shipped with the package load with one call and drive the env like any policy."""
import numpy as np
import pytest

from fisher import make_env
from fisher.data.rollout import rollout
from fisher.learn.pretrained import available_pretrained, pretrained
from fisher.policies import make_policy

SHIPPED = available_pretrained()


def test_something_is_shipped():
    assert ("madac", "1", 2) in SHIPPED


@pytest.mark.parametrize("algorithm,scenario,n", SHIPPED)
def test_shipped_policy_runs(algorithm, scenario, n):
    policy = pretrained(algorithm, scenario, n)
    assert policy.n_agents == n and policy.meta["algorithm"] == algorithm
    env = make_env(scenario, n, sim="sim2", seed=0)
    obs, _ = env.reset()
    policy.reset(env)
    act = policy.act(np.stack([obs[a] for a in env.possible_agents]), None)
    assert act.shape == (n, 2) and np.all(act[:, 0] >= 0) and np.all(np.abs(act[:, 1]) <= 1.0)


def test_pretrained_spec_picks_the_envs_scenario_and_n():
    policy = make_policy("madac:pretrained")
    env = make_env("1", 2, sim="sim2", seed=0)
    rec = rollout(env, policy, seed=0)
    assert rec.n_steps > 10 and rec.controller == "madac:pretrained"
    with pytest.raises(ValueError, match="no pretrained madac policy for scenario 'G1'"):  # none ships for G1
        policy.reset(make_env("G1", 2, sim="sim2", seed=0))


def test_the_command_line_runs_learned_policies_on_one_torch_thread():
    # Two intra-op threads on a loaded 2-core machine made a control step 100x slower (27 ms).
    import torch

    from fisher.cli import _check_policy
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        _check_policy("--policy", "madac:pretrained", "sim2")
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("n_agents", [2, 3, pytest.param(4, marks=pytest.mark.xfail(
    strict=True, reason="the shipped N = 4 model (3000 steps) closes in on the target: 8.3 +- 3.0 m in "
                        "fisher/learn/pretrained/README.md; 4.5 m on this layout"))])
def test_shipped_maigdt_tracks_with_the_demonstration_it_carries(n_agents):
    from fisher.eval.metrics import metrics
    policy = make_policy("maigdt:pretrained")
    rec = rollout(make_env("1", n_agents, sim="sim2", randomize=True), policy, seed=100_000)
    assert rec.controller == "maigdt:pretrained" and rec.termination_reason == "time_limit"
    m = metrics(rec)
    assert 10.0 < m["min_distance_mean"] < 14.0 and m["danger_time_s"] == 0.0  # the expert keeps 12 m
    # The team stays linked as the expert's does: lambda about 50 N (Table I's lambda_0 = 50 N).
    assert m["consistency_mean"] > 45.0 * n_agents


def test_the_cw_task_reads_scenario_2s_files_because_it_is_scenario_2s_layout():
    from fisher.learn.pretrained import SAME_LAYOUT, pretrained_path
    from fisher.sim.scenarios import get_scenario, scenario_to_dict

    for alias, scenario in SAME_LAYOUT.items():
        a, b = scenario_to_dict(get_scenario(alias)), scenario_to_dict(get_scenario(scenario))
        for d in (a, b):
            d.pop("name"), d.pop("description", None)
        assert a == b  # the alias holds only while the two layouts are one
        assert pretrained_path("madac", alias, 2) == pretrained_path("madac", scenario, 2)
    assert pretrained_path("madac", "2-ccw", 2).name == "madac_s2-ccw_n2.safetensors"  # the mirror is not scenario 2
    policy = make_policy("madac:pretrained")
    policy.reset(make_env("2-cw", 2, sim="sim2", seed=0))
    assert policy._policy.meta["scenario"] == "2"


@pytest.mark.parametrize("n", [3, 4])
def test_shipped_scenario4_maigdt_holds_the_fastest_target_clear_of_the_obstacles(n):
    # Table II's layout 400003 (target at 1.47 m/s), which every model before the apf-feedback DAgger
    # iterations lost; the shipped models (float16) kept 11.9 m (N = 3) and 12.91 m (N = 4) there, APF 12.1 m.
    from fisher.eval.metrics import metrics
    rec = rollout(make_env("4", n, sim="sim2", randomize=True), make_policy("maigdt:pretrained"), seed=400_003)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit" and m["danger_time_s"] == 0.0
    assert 11.0 < m["min_distance_mean"] < 13.5 and m["consistency_mean"] > 45.0 * n

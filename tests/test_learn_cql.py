"""CQL: the conservative term by hand, it keeps Q down off the data, learns the data's best action,
and the offline loop resumes exactly and refuses bad input."""
import math

import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.cli import main
from fisher.data.dataset import record_dataset
from fisher.learn import offline as offline_module
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.cql import CQL, CQLConfig, soft_maximum
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.offline import OfflineConfig, train_offline
from fisher.learn.sac import SAC, SACConfig
from fisher.policies import make_policy
from resume_check import assert_same_arrays, comparable, interrupted_then_resumed

torch.set_num_threads(1)
BOX = ([-1.0, -1.0], [1.0, 1.0])
REFERENCE = NormalisedReward(random=-3000.0, expert=-50.0)


def test_soft_maximum_by_hand():
    # Q = 0.7 everywhere on [-1, 1]^2, uniform samples (density 1/4): log int e^0.7 da = 0.7 + log 4.
    q = torch.full((5, 30), 0.7)
    torch.testing.assert_close(soft_maximum(q, torch.full((5, 30), -math.log(4.0))),
                               torch.full((5,), 0.7 + math.log(4)))
    # Two samples of density 1 with Q = 0 and log 3: log((e^0 + e^log 3) / 2) = log 2.
    assert soft_maximum(torch.tensor([0.0, math.log(3.0)]), torch.zeros(2)).item() == pytest.approx(math.log(2.0))


def _action_blind(model):
    """Zero the critics' first-layer weights on the action inputs: Q then depends on the state only."""
    with torch.no_grad():
        model.critic.net.layers[0].weight[:, model.obs_dim:, :] = 0.0


def test_the_gap_of_a_q_constant_in_the_action_is_log_volume_and_has_no_gradient(monkeypatch):
    torch.manual_seed(0)
    cql = CQL(2, 3, *BOX, CQLConfig(SACConfig(hidden=16)))
    _action_blind(cql)
    obs, next_obs, actions = torch.randn(2, 8, 3), torch.randn(2, 8, 3), torch.rand(2, 8, 2) * 2 - 1
    q_data = cql.critic(cql.critic_input(obs, actions))
    gap = cql.conservative_gap(obs, next_obs, q_data)  # (2 critics, 2 agents)
    assert gap.shape == (2, 2)
    gap.sum().backward()
    # d/dtheta [logsumexp_j(c - log p_j) - c] = (sum_j softmax_j - 1) dc/dtheta = 0 for any samples,
    # for every weight that moves the state-only value c (all but the zeroed action weights, whose
    # gradient is what would make Q depend on the action).
    first = cql.critic.net.layers[0].weight
    assert first.grad[:, 3:].abs().max() > 1e-4
    assert first.grad[:, :3].abs().max() < 1e-5
    for p in list(cql.critic.parameters()):
        if p is not first:
            assert p.grad.abs().max() < 1e-5
    # With the policy replaced by uniform draws (density 1/4 in the critic's units) all 30 samples are
    # uniform, and the gap is log int_{[-1,1]^2} da = log 4 whatever Q's (state-only) value.
    actor = cql.actor

    def uniform_policy(o):
        a = actor.centre + actor.scale * (2 * torch.rand(o.shape[:2] + (2,)) - 1)
        logp_env = torch.full(o.shape[:2], -math.log(4.0)) - torch.log(actor.scale).sum()
        return a, logp_env, a
    monkeypatch.setattr(actor, "forward", uniform_policy)
    gap = cql.conservative_gap(obs, next_obs, cql.critic(cql.critic_input(obs, actions)))
    torch.testing.assert_close(gap, torch.full((2, 2), math.log(4.0)))


def _pair(seed=0, **cql_kw):
    """A CQL and a plain SAC with identical initial weights (2 agents, obs (x, indicator))."""
    sac_cfg = SACConfig(hidden=32, batch_size=64, lr=1e-3, gamma=0.5, initial_alpha=0.1)
    torch.manual_seed(seed)
    cql = CQL(2, 2, *BOX, CQLConfig(sac_cfg, **cql_kw))
    torch.manual_seed(seed)
    sac = SAC(2, 2, *BOX, sac_cfg)
    return cql, sac


def _states(g, b=64):
    x = torch.rand(2, b, 1, generator=g) * 2 - 1
    return torch.cat([x, torch.zeros_like(x)], dim=-1)


def _q(model, obs, action):
    a = torch.tensor(action).expand(obs.shape[:2] + (2,))
    return model.critic(model.critic_input(obs, a)).min(dim=0).values.mean().item()


def test_the_critic_loss_adds_five_times_the_gap_over_thirty_sampled_actions_per_state():
    assert (CQLConfig().conservative_weight, CQLConfig().n_action_samples) == (5.0, 10)  # the CQL paper's
    cql, sac = _pair()  # the defaults: weight 5, 10 samples of each of the three kinds
    g = torch.Generator().manual_seed(2)
    batch = {"obs": _states(g, 16), "next_obs": _states(g, 16), "actions": torch.rand(2, 16, 2, generator=g)}
    reward, alpha = torch.rand(2, 16, generator=g), torch.full((2, 1), 0.1)
    rows = []
    critic = cql.critic

    class Counting(torch.nn.Module):  # the number of (s, a) rows each critic call scores
        def forward(self, x):
            rows.append(x.shape[1])
            return critic(x)
    cql.critic = Counting()
    torch.manual_seed(7)
    loss, _, extra = cql.critic_loss(batch, reward, alpha)
    cql.critic = critic
    assert rows == [16, 3 * 10 * 16]  # the data's actions, then 10 uniform, 10 pi(s), 10 pi(s') per state
    torch.manual_seed(7)  # the same draws: SAC's Bellman loss, then the gap, by hand from the pieces
    bellman, q, _ = sac.critic_loss(batch, reward, alpha)
    gap = cql.conservative_gap(batch["obs"], batch["next_obs"], q)
    torch.testing.assert_close(loss, bellman + 5.0 * gap.sum())
    assert extra["cql_penalty"] == pytest.approx(5.0 * gap.sum().item() / 2)
    assert extra["bellman_loss"] == pytest.approx(bellman.item() / 2)


def test_the_penalty_pushes_q_down_off_the_data_relative_to_the_data():
    cql, sac = _pair()
    g = torch.Generator().manual_seed(1)
    for _ in range(150):  # every data action is (0.5, 0.5), every reward 0
        batch = {"obs": _states(g), "next_obs": _states(g), "actions": torch.full((2, 64, 2), 0.5)}
        for model in (cql, sac):
            model.update(batch, torch.zeros(2, 64))
    obs = _states(g)
    margin = {name: _q(m, obs, [0.5, 0.5]) - _q(m, obs, [-0.9, -0.9]) for name, m in (("cql", cql), ("sac", sac))}
    assert margin["cql"] > 0.5 and margin["cql"] > margin["sac"] + 0.5, margin


def test_cql_learns_the_datas_best_action_and_does_not_overestimate_unseen_actions():
    """A bandit-like point task: reward a_1 + a_2 on the data's actions, all in [-1, 0]^2: half of them
    near the good action (-0.1, -0.1), half uniform.

    Outside the data the true reward is -|a_1| - |a_2| (it never shows): plain SAC extrapolates the
    rise into the unseen quadrant and chases it; CQL stays on the data's good action."""
    cql, sac = _pair(seed=2)
    g = torch.Generator().manual_seed(3)
    for _ in range(600):
        good = (-0.1 + 0.05 * torch.randn(2, 64, 2, generator=g)).clamp(max=0.0)
        a = torch.where(torch.rand(2, 64, 1, generator=g) < 0.5, good, -torch.rand(2, 64, 2, generator=g))
        batch = {"obs": _states(g), "next_obs": _states(g), "actions": a}
        for model in (cql, sac):
            model.update(batch, a.sum(-1))
    obs = _states(g, 256)
    act = cql.act(obs, deterministic=True)
    assert (act - torch.tensor([-0.1, -0.1])).abs().max() < 0.1, act
    # Q of the unseen corner (true reward -2 per step): CQL well below SAC's, and below its own Q on the data.
    q_cql, q_sac = _q(cql, obs, [1.0, 1.0]), _q(sac, obs, [1.0, 1.0])
    assert q_cql < q_sac - 1.0, (q_cql, q_sac)
    assert q_cql < _q(cql, obs, [-0.1, -0.1]) - 1.0, q_cql
    assert sac.act(obs, deterministic=True).mean() > 0.3  # the overestimation plain SAC falls for


# ------------------------------------------------------------------ the offline loop and the CLI
class ConstantPolicy:
    name = "constant"

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        return np.tile([1.8, -0.2], (self.n, 1))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "constant.npz"
    record_dataset(make_env("1", 2, sim="sim2"), ConstantPolicy(), [0], scenario="1", expert="constant",
                   randomize=False, path=path, progress=False)
    return path


def _quick(**kw):
    cfg = dict(steps=6, eval_every=2, checkpoint_every=2, eval_episodes=1, randomize=False)
    cfg.update(kw)
    return CQLConfig(SACConfig(hidden=16, batch_size=32)), OfflineConfig(**cfg)


def test_offline_resume_equals_uninterrupted_and_the_policy_loads_as_cql(dataset, tmp_path, monkeypatch):
    learner, cfg = _quick()
    full = train_offline(learner, cfg, [dataset], tmp_path / "full", reference=REFERENCE, progress=False)
    assert [r["step"] for r in full] == [2, 4, 6]
    for name in ("log.csv", "curve.png", "policy.safetensors", "checkpoint.safetensors", "config.json"):
        assert (tmp_path / "full" / name).is_file(), name
    header = (tmp_path / "full" / "log.csv").read_text().splitlines()[0]
    assert header.startswith("step,wall_s,normalised_reward,eval_return") and "cql_penalty" in header

    def at_cut():
        _, meta = load_checkpoint(tmp_path / "cut" / "checkpoint.safetensors", "offline-training")
        assert meta["counters"]["steps"] == 2

    resumed = interrupted_then_resumed(
        monkeypatch, offline_module,
        lambda: train_offline(learner, cfg, [dataset], tmp_path / "cut", reference=REFERENCE, progress=False),
        lambda: train_offline(None, None, None, tmp_path / "cut", resume=True, progress=False), at_cut)
    assert comparable(resumed) == comparable(full)
    a, _ = load_checkpoint(tmp_path / "full" / "checkpoint.safetensors", "offline-training")
    b, _ = load_checkpoint(tmp_path / "cut" / "checkpoint.safetensors", "offline-training")
    assert_same_arrays(a, b)
    policy = make_policy(f"cql:{tmp_path / 'full'}")
    assert policy.name.startswith("cql:") and policy.meta["algorithm"] == "cql"
    # Saved and loaded, the actors act as the trained ones did: the file's policy, rolled out one episode
    # at a time, scores the return the run logged for its last evaluation (its actors, batched).
    from fisher.learn.evaluate import policy_returns
    again = policy_returns(policy, cfg.scenario, cfg.n_agents, cfg.env_config(), cfg.eval_seeds())
    assert float(np.mean(again)) == pytest.approx(full[-1]["eval_return"], rel=1e-9)
    with pytest.raises(ValueError, match="not empty"):
        train_offline(learner, cfg, [dataset], tmp_path / "full", reference=REFERENCE, progress=False)
    with pytest.raises(ValueError, match="2 AUVs"):
        train_offline(learner, _quick(n_agents=3)[1], [dataset], tmp_path / "n3", reference=REFERENCE,
                      progress=False)


def test_cli_train_cql_refuses_bad_input_before_any_work(dataset, tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "f").write_text("x")
    cases = [
        (["train", "cql", "--dataset", str(dataset), "--out", str(tmp_path / "full")], "not empty"),
        (["train", "cql", "--dataset", str(dataset), "--agents", "3", "--out", str(tmp_path / "a")], "2 AUVs"),
        (["train", "cql", "--dataset", str(dataset), "--dataset", str(tmp_path / "none.npz"),
          "--out", str(tmp_path / "b")], "none.npz"),
        (["train", "cql", "--out", str(tmp_path / "c")], "--dataset"),
        (["train", "cql", "--demos", str(dataset), "--dataset", str(dataset), "--out", str(tmp_path / "d")],
         "--demos"),
        (["train", "cql", "--resume", str(tmp_path / "full")], "checkpoint"),
        (["train", "sac-ctde", "--dataset", str(dataset), "--out", str(tmp_path / "e")], "--dataset"),
        (["train", "cql", "--dataset", str(dataset), "--eval-every", "3", "--checkpoint-every", "10",
          "--out", str(tmp_path / "g")], "multiple"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]

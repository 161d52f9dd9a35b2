"""SAC+CTDE: centralised critics read the team, actors their own observation; it learns and resumes."""
import numpy as np
import pytest
import torch

from fisher.learn import train as train_module
from fisher.learn.buffers import ObservationScaler, ReplayBuffer
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.evaluate import NormalisedReward, failure_reward
from fisher.learn.sac import SACConfig
from fisher.learn.sac_ctde import SACCTDE, CentralisedCriticSAC, SACCTDEConfig
from fisher.learn.train import TrainConfig, config_from_json, config_to_json, train
from resume_check import assert_same_arrays, comparable, interrupted_then_resumed

LOW, HIGH = [0.0, -1.0], [2.4, 1.0]


def _batch(n=3, b=5, d=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, b, d, generator=g),
            torch.rand(n, b, 2, generator=g) * torch.tensor([2.4, 2.0]) - torch.tensor([0.0, 1.0]))


def test_the_critic_sees_every_agents_observation_and_action_the_actor_only_its_own():
    torch.manual_seed(0)
    sac = CentralisedCriticSAC(3, 4, LOW, HIGH, SACConfig(hidden=16))
    obs, act = _batch()
    assert sac.critic_input(obs, act).shape == (3, 5, 3 * (4 + 2))
    q = sac.critic(sac.critic_input(obs, act))
    for j in range(3):  # perturb agent j alone: every agent's Q moves
        o2, a2 = obs.clone(), act.clone()
        o2[j] += 0.5
        a2[j, :, 1] *= -1
        assert torch.all((sac.critic(sac.critic_input(o2, a2)) - q).abs().amax(dim=-1) > 1e-5), j
        mean = sac.actor(obs)[2]
        mean2 = sac.actor(o2)[2]
        others = [i for i in range(3) if i != j]
        torch.testing.assert_close(mean2[others], mean[others])  # other actors do not see agent j
        assert (mean2[j] - mean[j]).abs().max() > 1e-5


def test_in_the_actor_loss_critic_i_gets_only_agent_is_fresh_action():
    sac = CentralisedCriticSAC(3, 4, LOW, HIGH, SACConfig(hidden=16))
    obs, buf = _batch()
    _, fresh = _batch(seed=1)
    x = sac.actor_critic_input(obs, buf, fresh)
    for i in range(3):
        want = buf.clone()
        want[i] = fresh[i]
        torch.testing.assert_close(x[i], sac.critic_input(obs, want)[i])
    # Gradients: agent 1's row depends on agent 1's fresh action only.
    fresh = fresh.clone().requires_grad_(True)
    sac.actor_critic_input(obs, buf, fresh)[1].sum().backward()
    g = fresh.grad.abs().sum(dim=(1, 2))
    assert g[1] > 0 and g[0] == 0 and g[2] == 0


def test_absorbing_transitions_are_paid_the_failure_reward():
    learner = SACCTDE(2, 3, LOW, HIGH, ObservationScaler(np.zeros(3), np.ones(3)), SACCTDEConfig(SACConfig(hidden=8)))
    assert learner.absorbing_reward == pytest.approx(failure_reward(2))
    assert learner.absorbing_reward < -1.0  # worse than any tracking step, so ending early does not pay
    buf = ReplayBuffer(16, 2, 3, LOW, HIGH)
    buf.add(np.ones((1, 2, 3)), np.ones((1, 2, 2)), np.ones((1, 2, 3)), -0.1 * np.ones((1, 2)), [True])
    captured = {}
    real = learner.sac.update
    learner.sac.update = lambda batch, reward: captured.setdefault("r", reward) is None or real(batch, reward)
    batch = {k: torch.from_numpy(np.swapaxes(v[:2], 0, 1).copy()) for k, v in
             (("obs", buf.obs), ("actions", buf.actions), ("next_obs", buf.next_obs), ("env_reward", buf.env_reward))}
    learner.update(batch)
    r = captured["r"]
    np.testing.assert_allclose(r[:, 0].numpy(), -0.1, rtol=1e-6)  # into the absorbing state: the real reward
    np.testing.assert_allclose(r[:, 1].numpy(), failure_reward(2), rtol=1e-6)  # the self-loop


def test_two_particles_learn_to_reach_their_goals():
    """Each particle i moves by 0.2 a_i and is paid -|x_i|; the critics see both."""
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    learner = SACCTDE(2, 2, [-1.0, -1.0], [1.0, 1.0], ObservationScaler(np.zeros(2), np.ones(2)),
                      SACCTDEConfig(SACConfig(hidden=64, gamma=0.9, lr=1e-3)))
    buf = ReplayBuffer(20_000, 2, 2, [-1.0, -1.0], [1.0, 1.0])

    def run(episodes, learn):
        finals = []
        for _ in range(episodes):
            x = rng.uniform(-1, 1, (1, 2, 2)).astype(np.float32)
            for _ in range(15):
                a = learner.act(x) if learn is not None else rng.uniform(-1, 1, (1, 2, 2))
                x2 = np.clip(x + 0.2 * a, -2, 2).astype(np.float32)
                if learn:
                    buf.add(x, a, x2, -np.linalg.norm(x2, axis=-1), [False])
                    if buf.size >= 256:
                        learner.update(buf.sample(128))
                x = x2
            finals.append(float(np.linalg.norm(x, axis=-1).mean()))
        return float(np.mean(finals))

    random_final = run(30, None)
    run(120, True)
    learned = run(30, False)
    assert random_final > 0.5
    assert learned < 0.2, (learned, random_final)


def test_sac_ctde_trains_in_sim2_resumes_and_refuses_demonstrations(tmp_path, monkeypatch):
    learner = SACCTDEConfig(SACConfig(hidden=16, batch_size=32))
    cfg = TrainConfig(episodes=4, n_envs=4, warmup_steps=200, updates_per_step=1, eval_every=2, checkpoint_every=2,
                      eval_episodes=1, randomize=False, reward_setting="split")
    ref = NormalisedReward(random=-3000.0, expert=-50.0)
    assert config_from_json(config_to_json(learner, cfg)) == (learner, cfg)
    with pytest.raises(ValueError, match="takes no demonstrations"):
        train(learner, cfg, tmp_path / "demos.npz", tmp_path / "x", reference=ref, progress=False)
    rows = train(learner, cfg, None, tmp_path / "run", reference=ref, progress=False)
    assert [r["episode"] for r in rows][-1] >= 4
    assert np.isfinite(rows[-1]["critic_loss"]) and np.isnan(rows[-1]["disc_loss"])
    _, meta = load_checkpoint(tmp_path / "run" / "checkpoint.safetensors", "training")
    assert meta["algorithm"] == "sac-ctde" and meta["config"]["train"]["reward_setting"] == "split"
    _, pmeta = load_checkpoint(tmp_path / "run" / "policy.safetensors", "policy")
    assert pmeta["algorithm"] == "sac-ctde" and pmeta["reward_setting"] == "split"

    def at_cut():
        _, cut = load_checkpoint(tmp_path / "cut" / "checkpoint.safetensors", "training")
        assert cut["counters"]["episodes"] < rows[-1]["episode"]

    resumed = interrupted_then_resumed(
        monkeypatch, train_module,
        lambda: train(learner, cfg, None, tmp_path / "cut", reference=ref, progress=False),
        lambda: train(None, None, None, tmp_path / "cut", resume=True, progress=False), at_cut)
    assert comparable(resumed) == comparable(rows)
    a, _ = load_checkpoint(tmp_path / "run" / "policy.safetensors", "policy")
    b, _ = load_checkpoint(tmp_path / "cut" / "policy.safetensors", "policy")
    assert_same_arrays(a, b)

"""SAC solves a tiny task: one particle learns to reach the origin."""
import numpy as np
import torch

from fisher.learn.buffers import ReplayBuffer
from fisher.learn.sac import SAC, SACConfig


def _run(agent, rng, episodes, buf=None, learn=False, steps=15):
    """Particles start in [-1, 1]^2 and move by 0.2 a per step; reward -|x|.  Returns the mean final |x|."""
    finals = []
    for _ in range(episodes):
        x = rng.uniform(-1, 1, (1, 1, 2)).astype(np.float32)  # (E=1, N=1, D=2)
        for _ in range(steps):
            obs = torch.from_numpy(np.concatenate([x, np.zeros((1, 1, 1), np.float32)], -1)).transpose(0, 1)
            a = agent.act(obs).transpose(0, 1).numpy() if agent is not None else rng.uniform(-1, 1, (1, 1, 2))
            x2 = np.clip(x + 0.2 * a, -2, 2).astype(np.float32)
            r = -np.linalg.norm(x2, axis=-1)
            if buf is not None:
                buf.add(x, a, x2, r, terminated=np.array([False]))
            if learn and buf.size >= 256:
                batch = buf.sample(128)
                agent.update(batch, batch["env_reward"])
            x = x2
        finals.append(float(np.linalg.norm(x)))
    return float(np.mean(finals))


def test_sac_learns_to_reach_a_point():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent = SAC(1, 3, [-1.0, -1.0], [1.0, 1.0], SACConfig(hidden=64, gamma=0.9, lr=1e-3))
    buf = ReplayBuffer(20_000, 1, 2, [-1.0, -1.0], [1.0, 1.0])
    random_final = _run(None, np.random.default_rng(1), 30)
    _run(agent, rng, 120, buf, learn=True)  # 1800 steps, ~1550 updates
    learned = _run(agent, np.random.default_rng(1), 30)
    assert random_final > 0.5
    assert learned < 0.15, (learned, random_final)


def test_batched_update_matches_separate_learners():
    """Two agents in one SAC get the same update as the same weights trained one at a time."""
    torch.manual_seed(0)
    joint = SAC(2, 4, [0.0, -1.0], [2.4, 1.0], SACConfig(hidden=16))
    singles = [SAC(1, 4, [0.0, -1.0], [2.4, 1.0], SACConfig(hidden=16)) for _ in range(2)]
    for i, single in enumerate(singles):  # copy agent i's weights into the single learner
        for (name, p_joint), (_, p_single) in zip(joint.named_parameters(), single.named_parameters()):
            if name == "log_alpha":
                p_single.data[:] = p_joint.data[i]
            elif name.startswith("critic."):  # 2N members: [Q1 of agents..., Q2 of agents...]
                p_single.data[:] = p_joint.data[[i, 2 + i]]
            else:
                p_single.data[:] = p_joint.data[i:i + 1]
        single.critic_target.load_state_dict(single.critic.state_dict())
    g = torch.Generator().manual_seed(5)
    batch = {k: torch.rand(2, 32, d, generator=g) for k, d in (("obs", 4), ("next_obs", 4))}
    batch["actions"] = torch.rand(2, 32, 2, generator=g) * torch.tensor([2.4, 2.0]) - torch.tensor([0.0, 1.0])
    reward = torch.randn(2, 32, generator=g)
    torch.manual_seed(11)
    noise_joint = torch.randn(2, 2, 32, 2)
    # Same sampling noise for both: patch randn_like to replay the recorded draws per agent.
    draws = iter([noise_joint[0], noise_joint[1]])
    orig = torch.randn_like
    torch.randn_like = lambda t: next(draws)
    try:
        joint.update(batch, reward)
        for i, single in enumerate(singles):
            draws = iter([noise_joint[0][i:i + 1], noise_joint[1][i:i + 1]])
            torch.randn_like = lambda t, d=draws: next(d)
            single.update({k: v[i:i + 1] for k, v in batch.items()}, reward[i:i + 1])
    finally:
        torch.randn_like = orig
    for i, single in enumerate(singles):
        torch.testing.assert_close(single.actor.net.layers[0].weight.data[0], joint.actor.net.layers[0].weight.data[i])
        torch.testing.assert_close(single.critic.net.layers[1].weight.data[1],
                                   joint.critic.net.layers[1].weight.data[2 + i])
        torch.testing.assert_close(single.log_alpha.data[0], joint.log_alpha.data[i])

"""PPO and GAIL+PPO: GAE and the clipped loss by hand, the rollout's minibatches, agent batching, a tiny task."""
import numpy as np
import pytest
import torch

from fisher.learn.buffers import ObservationScaler, ReplayBuffer, RolloutBuffer, compute_gae
from fisher.learn.discriminator import DiscriminatorConfig
from fisher.learn.gail_ppo import GAILPPO, GAILPPOConfig
from fisher.learn.policy import load_policy, save_policy
from fisher.learn.ppo import PPO, PPOConfig, clipped_loss

LOW, HIGH = [0.0, -1.0], [2.4, 1.0]


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


# --- GAE, 5 steps: a termination at t = 1, a truncation at t = 3, the rollout ends at t = 4 ---
GAMMA, LAM = 0.9, 0.5
R = [1.0, 2.0, 3.0, 4.0, 5.0]
V = [0.5, 1.0, 1.5, 2.0, 2.5]
# V of the observation each step led to; at t = 1 the terminal one (must be ignored), at t = 3 the
# truncated episode's true last observation (not V[4], which belongs to the next episode).
NV = [1.0, 9.0, 2.0, 3.0, 4.0]
TERM = [False, True, False, False, False]
TRUNC = [False, False, False, True, False]
# By hand: delta_t = r_t + 0.9 (1 - term_t) NV_t - V_t
#   = 1 + 0.9 - 0.5 = 1.4;  2 - 1 = 1.0;  3 + 1.8 - 1.5 = 3.3;  4 + 2.7 - 2 = 4.7;  5 + 3.6 - 2.5 = 6.1
# A_t = delta_t + 0.45 (not cut at t) A_{t+1}:
#   A_4 = 6.1;  A_3 = 4.7 (truncated);  A_2 = 3.3 + 0.45 * 4.7 = 5.415;  A_1 = 1.0 (terminated);
#   A_0 = 1.4 + 0.45 * 1.0 = 1.85;  returns = A + V.
ADV = [1.85, 1.0, 5.415, 4.7, 6.1]
RET = [2.35, 2.0, 6.915, 6.7, 8.6]


def test_gae_by_hand_with_a_termination_and_a_truncation():
    adv, ret = compute_gae(np.array(R), np.array(V), np.array(NV), np.array(TERM), np.array(TRUNC), GAMMA, LAM)
    assert isinstance(adv, np.ndarray)
    np.testing.assert_allclose(adv, ADV, rtol=1e-6)
    np.testing.assert_allclose(ret, RET, rtol=1e-6)
    # Torch in, torch out; and batch axes (T, E, N) with flags (T, E) broadcast over the agents.
    # Env 1 has no episode ends: the plain discounted recursion over all 5 steps.
    r = torch.tensor(R)[:, None, None].expand(5, 2, 3)
    v, nv = torch.tensor(V)[:, None, None].expand(5, 2, 3), torch.tensor(NV)[:, None, None].expand(5, 2, 3)
    term = torch.stack([torch.tensor(TERM), torch.zeros(5, dtype=torch.bool)], 1)
    trunc = torch.stack([torch.tensor(TRUNC), torch.zeros(5, dtype=torch.bool)], 1)
    adv_b, ret_b = compute_gae(r, v, nv, term, trunc, GAMMA, LAM)
    assert isinstance(adv_b, torch.Tensor) and adv_b.shape == (5, 2, 3)
    np.testing.assert_allclose(adv_b[:, 0].numpy(), np.tile(np.array(ADV)[:, None], (1, 3)), rtol=1e-6)
    delta = np.array(R) + GAMMA * np.array(NV) - np.array(V)
    plain = np.zeros(5)
    for t in range(4, -1, -1):
        plain[t] = delta[t] + GAMMA * LAM * (plain[t + 1] if t < 4 else 0.0)
    np.testing.assert_allclose(adv_b[:, 1, 2].numpy(), plain, rtol=1e-6)
    np.testing.assert_allclose((ret_b - adv_b).numpy(), v.numpy(), rtol=1e-6)
    with pytest.raises(ValueError):
        compute_gae(r, v, nv, term[:, :1].T, trunc, GAMMA, LAM)


def test_clipped_loss_by_hand():
    ratio = torch.tensor([1.0, 1.5, 0.5, 1.1, 0.7])
    adv = torch.tensor([1.0, 2.0, -1.0, -2.0, 3.0])
    old = torch.tensor([-1.0, -2.0, 0.5, -0.3, -4.0])
    logp = (old + ratio.log()).requires_grad_(True)
    loss, kl, clip_frac = clipped_loss(logp, old, adv, 0.2)
    # min(r A, clip(r, 0.8, 1.2) A): 1;  min(3, 2.4) = 2.4;  min(-0.5, -0.8) = -0.8;  min(-2.2, -2.2) = -2.2;
    # min(2.1, 2.4) = 2.1 (the unclipped, pessimistic term).  Mean 2.5 / 5 = 0.5, negated.
    assert loss.item() == pytest.approx(-0.5, abs=1e-6)
    assert clip_frac.item() == pytest.approx(3 / 5)  # |r - 1| > 0.2 at 1.5, 0.5, 0.7
    # KL estimate mean((r - 1) - log r) = (0 + 0.094535 + 0.193147 + 0.004690 + 0.056675) / 5
    assert kl.item() == pytest.approx(0.0698094, abs=1e-6)
    # Where the clipped term is the minimum (samples 1, 2) no gradient flows; elsewhere d/dlogp = -r A / 5.
    loss.backward()
    np.testing.assert_allclose(logp.grad.numpy(), [-0.2, 0.0, 0.0, 0.44, -0.42], atol=1e-6)
    # Batched (N, B): one loss per agent.
    loss2, _, _ = clipped_loss(torch.stack([logp.detach(), old]), torch.stack([old, old]), torch.stack([adv, adv]), 0.2)
    np.testing.assert_allclose(loss2.numpy(), [-0.5, -adv.mean().item()], atol=1e-6)


def _filled_rollout(t=5, e=3, n=2, d=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    buf = RolloutBuffer(t, e, n, d)
    for s in range(t):
        obs = torch.randn(e, n, d, generator=g)
        buf.add(obs, torch.rand(e, n, 2, generator=g), torch.randn(e, n, 2, generator=g),
                torch.randn(e, n, generator=g), torch.randn(e, n, generator=g), torch.randn(e, n, generator=g),
                torch.rand(e, generator=g) < 0.2, torch.rand(e, generator=g) < 0.2, obs + 0.1)
    return buf


def test_rollout_minibatches_cover_every_row_once_per_epoch_agent_first():
    t, e, n, d = 5, 3, 2, 4
    buf = RolloutBuffer(t, e, n, d)
    rid = lambda s, b, i: 100.0 * s + 10.0 * b + i  # noqa: E731 - a (t, e, agent) id written into every field
    for s in range(t):
        ids = torch.tensor([[rid(s, b, i) for i in range(n)] for b in range(e)])  # (E, N)
        buf.add(ids[..., None].expand(e, n, d), ids[..., None].expand(e, n, 2), ids[..., None].expand(e, n, 2) + 0.5,
                ids, ids, ids, np.zeros(e, bool), np.zeros(e, bool), ids[..., None].expand(e, n, d))
    assert buf.full
    with pytest.raises(RuntimeError):
        buf.add(*([np.zeros((e, n, d))] + [np.zeros((e, n, 2))] * 2 + [np.zeros((e, n))] * 3
                  + [np.zeros(e, bool)] * 2 + [np.zeros((e, n, d))]))
    buf.advantages[:] = buf.rewards + 0.25
    buf.returns[:] = buf.rewards + 0.75
    orders = []
    for _ in range(2):
        seen = []
        batches = list(buf.minibatches(4, obs_fn=lambda o: o * 2.0))
        assert [b["obs"].shape for b in batches] == [(n, 4, d)] * 3 + [(n, 3, d)]
        for b in batches:
            assert b["actions"].shape == b["pre_tanh"].shape == (n, b["obs"].shape[1], 2)
            for k in ("logp", "values", "advantages", "returns"):
                assert b[k].shape == (n, b["obs"].shape[1])
            key = b["logp"]  # (N, B) ids
            # Agent axis first: row i is agent i; all agents of one column are the same (t, e).
            assert ((key % 10) == torch.arange(n)[:, None]).all()
            assert (key[1] - key[0] == 1).all()
            # Every field of a sample comes from the same row; obs_fn applied.
            torch.testing.assert_close(b["obs"][..., 0], 2.0 * key)
            torch.testing.assert_close(b["pre_tanh"][..., 1], key + 0.5)
            torch.testing.assert_close(b["advantages"], key + 0.25)
            torch.testing.assert_close(b["returns"], key + 0.75)
            seen += key[0].tolist()
        assert sorted(seen) == sorted(rid(s, b, 0) for s in range(t) for b in range(e))
        orders.append(seen)
    assert orders[0] != orders[1]  # reshuffled each epoch
    buf.reset()
    assert buf.step == 0 and not buf.full


def _copy_agent(big: PPO, k: int, small: PPO) -> None:
    """Agent k's weights of a batched PPO into a single-agent PPO."""
    sd = small.state_dict()
    small.load_state_dict({name: (p[k:k + 1] if sd[name].shape != p.shape else p)
                           for name, p in big.state_dict().items()})


def test_batched_agents_equal_one_agent_at_a_time():
    torch.manual_seed(0)
    cfg = PPOConfig(hidden=16, layers=2, epochs=2, minibatch_size=4)
    big = PPO(2, 4, LOW, HIGH, cfg)
    smalls = [PPO(1, 4, LOW, HIGH, cfg) for _ in range(2)]
    for p in big.parameters():  # away from the near-constant initial policy head
        p.data.normal_(0.0, 0.3)
    for k, s in enumerate(smalls):
        _copy_agent(big, k, s)
    obs, u = torch.randn(2, 7, 4), torch.randn(2, 7, 2)
    a_big, _, lp_big, v_big = big.act(obs, deterministic=True)
    lpu_big, ent_big, _ = big.evaluate(obs, u)
    for k, s in enumerate(smalls):
        a, _, lp, v = s.act(obs[k:k + 1], deterministic=True)
        lpu, ent, _ = s.evaluate(obs[k:k + 1], u[k:k + 1])
        for x, y in ((a, a_big), (lp, lp_big), (v, v_big), (lpu, lpu_big), (ent, ent_big)):
            torch.testing.assert_close(x[0], y[k])

    # One update on a rollout, and the same update of each agent alone on its slice of it.  Agent 1's
    # rewards are 100x larger: its gradients are clipped far more, which must not shrink agent 0's step.
    roll = _filled_rollout(t=6, e=2, n=2, d=4, seed=1)
    roll.rewards[..., 1] *= 100.0
    singles = []
    for k in range(2):
        r = RolloutBuffer(6, 2, 1, 4)
        for name in ("obs", "next_obs", "actions", "pre_tanh", "logp", "values", "rewards"):
            getattr(r, name).copy_(getattr(roll, name)[:, :, k:k + 1])
        r.terminated.copy_(roll.terminated)
        r.truncated.copy_(roll.truncated)
        r.step = roll.step
        singles.append(r)
    torch.manual_seed(5)
    big.update(roll)
    for k, s in enumerate(smalls):
        torch.manual_seed(5)  # the same minibatch order
        s.update(singles[k])
        for (name, p_big), p in zip(big.named_parameters(), s.parameters()):
            torch.testing.assert_close(p[0], p_big[k], atol=2e-6, rtol=1e-5, msg=name)


class PointReach:
    """E episodes of N points in the plane, each steering to its own goal (a tiny vectorised env).

    obs (E, N, 2): own position minus own goal; action (E, N, 2) a velocity in [-1, 1]^2;
    reward -|obs| per agent; terminated once every point is within 0.1 of its goal;
    truncated after 25 steps (with ``terminate=False`` only that).  Same-step autoreset with the true
    last obs returned as final_obs.
    """

    def __init__(self, e, n, seed, terminate=True):
        self.e, self.n, self.rng, self.terminate = e, n, np.random.default_rng(seed), terminate
        self.goal = np.stack([np.linspace(-0.5, 0.5, n), np.zeros(n)], -1)  # agent i's own goal
        self.x = self._start(e)
        self.t = np.zeros(e, int)

    def _start(self, m):
        return self.rng.uniform(-1.0, 1.0, (m, self.n, 2))

    def obs(self):
        return (self.x - self.goal).astype(np.float32)

    def step(self, a):
        self.x = self.x + 0.2 * np.clip(a, -1.0, 1.0)
        self.t += 1
        dist = np.linalg.norm(self.x - self.goal, axis=-1)
        reward = -dist
        term = (dist < 0.1).all(-1) & self.terminate
        trunc = ~term & (self.t >= 25)
        final = self.obs()
        ended = term | trunc
        self.x[ended] = self._start(int(ended.sum()))
        self.t[ended] = 0
        return self.obs(), reward, term, trunc, final


def _episode_return(act, n_agents, episodes=32, terminate=True):
    env = PointReach(episodes, n_agents, seed=123, terminate=terminate)
    obs, total, alive = env.obs(), np.zeros((episodes, n_agents)), np.ones(episodes, bool)
    for _ in range(25):
        obs, r, term, trunc, _ = env.step(act(obs))
        total += r * alive[:, None]
        alive &= ~(term | trunc)
    return total.mean()


def test_ppo_learns_to_reach_goals():
    torch.manual_seed(0)
    e, n, t = 16, 2, 32
    ppo = PPO(n, 2, [-1.0, -1.0], [1.0, 1.0], PPOConfig(hidden=64, layers=2, minibatch_size=128, lr=1e-3,
                                                          rollout_steps=t))
    env = PointReach(e, n, seed=0)
    roll = RolloutBuffer(t, e, n, 2)

    def greedy(o):
        return ppo.act(torch.from_numpy(o).transpose(0, 1), deterministic=True)[0].transpose(0, 1).numpy()

    before = _episode_return(greedy, n)
    rng = np.random.default_rng(1)
    random = _episode_return(lambda o: rng.uniform(-1, 1, o.shape), n)
    obs = env.obs()
    for _ in range(12):  # 12 x 32 x 16 = 6144 env steps
        roll.reset()
        for _ in range(t):
            a, u, logp, v = ppo.act(torch.from_numpy(obs).transpose(0, 1))
            nxt, r, term, trunc, final = env.step(a.transpose(0, 1).numpy())
            roll.add(obs, a.transpose(0, 1), u.transpose(0, 1), logp.T, v.T, r, term, trunc, final)
            obs = nxt
        stats = ppo.update(roll)
    after = _episode_return(greedy, n)
    # Per agent: the untrained policy about -21, random actions about -25, straight to the goal about -1.8
    # (seeds 0-3 reach -1.83 to -1.90 in these 6144 steps).
    assert before < -10 and random < -10, (before, random)
    assert after > -4.0, (before, random, after, stats)
    assert set(stats) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "explained_variance"}


def test_gail_ppo_reward_is_the_discriminator_logit_and_the_policy_saves(tmp_path):
    torch.manual_seed(0)
    n, d, t, e = 2, 3, 8, 3
    rng = np.random.default_rng(0)
    scaler = ObservationScaler(rng.normal(size=d), rng.uniform(0.5, 2.0, d))
    cfg = GAILPPOConfig(ppo=PPOConfig(hidden=16, layers=2, epochs=1, minibatch_size=8),
                        disc=DiscriminatorConfig(hidden=16, layers=2), disc_steps_per_iteration=2, disc_batch_size=16)
    learner = GAILPPO(n, d, LOW, HIGH, scaler, cfg)
    expert = ReplayBuffer(100, n, d, LOW, HIGH)
    expert.add(rng.normal(size=(50, n, d)), rng.uniform(LOW, HIGH, (50, n, 2)), rng.normal(size=(50, n, d)),
               np.zeros((50, n)), np.zeros(50, bool))
    roll = RolloutBuffer(t, e, n, d)
    obs = rng.normal(size=(e, n, d)).astype(np.float32)
    for s in range(t):
        actions, extras = learner.explore(obs)
        assert actions.shape == (e, n, 2) and extras["logp"].shape == extras["value"].shape == (e, n)
        assert (actions >= np.array(LOW)).all() and (actions <= np.array(HIGH)).all()
        nxt = rng.normal(size=(e, n, d)).astype(np.float32)
        roll.add(obs=obs, actions=actions, reward=np.full((e, n), 1000.0), terminated=np.array([s == 3, False, False]),
                 truncated=np.array([False, s == 5, False]), next_obs=nxt, **extras)
        obs = nxt
    out = learner.update(roll, expert)
    assert {"disc_loss", "grad_penalty", "disc_accuracy", "disc_reward", "policy_loss", "approx_kl"} <= set(out)

    # The logit of the centralised D on the team's (scaled obs + indicator 0, action in [-1, 1]) of each (t, e).
    o = (roll.obs - scaler.mean) / scaler.std
    a = (roll.actions - torch.tensor([1.2, 0.0])) / torch.tensor([1.2, 1.0])
    x = torch.cat([o, torch.zeros(t, e, n, 1), a], -1)
    logit = learner.disc.net(x.reshape(1, t * e, -1)).reshape(t, e)
    torch.testing.assert_close(roll.rewards, logit[..., None].expand(t, e, n).detach())
    # ... and it is what GAE ran on.
    adv, _ = compute_gae(roll.rewards, roll.values, roll.next_values, roll.terminated, roll.truncated,
                         cfg.ppo.gamma, cfg.ppo.gae_lambda)
    torch.testing.assert_close(roll.advantages, adv)

    # The actor saves as a policy file; the loaded policy acts as learner.act(deterministic=True).
    save_policy(tmp_path / "policy.safetensors", learner.ppo.actor, scaler,
                {"algorithm": learner.algorithm, "n_agents": n, "obs_dim": d, "hidden": 16, "layers": 2})
    policy = load_policy(tmp_path / "policy.safetensors")
    np.testing.assert_allclose(policy.act(obs[0]), learner.act(obs, deterministic=True)[0], atol=1e-6)
    assert not np.allclose(learner.act(obs), learner.act(obs, deterministic=True))


def _straight_to_goal(obs):
    """PointReach's expert: full speed towards the goal, slowing for the last step."""
    return -obs / np.maximum(np.linalg.norm(obs, axis=-1, keepdims=True), 0.2)


def test_gail_ppo_learns_to_reach_goals_from_demonstrations_alone():
    # GAIL+PPO never sees PointReach's reward: D's logit is its only signal.  It must come close to the
    # expert whose (s, a) D was shown, from an untrained policy far from it.  The episodes run their
    # 25 steps (no termination at the goal): a logit reward that is positive on average would teach
    # an agent to put off a termination, whatever it meant (in the AUV tasks an episode ends only in
    # failure, so there it is the right incentive).
    torch.manual_seed(0)
    e, n, t, low, high = 16, 2, 32, [-1.0, -1.0], [1.0, 1.0]
    demo_env, expert = PointReach(e, n, seed=7, terminate=False), ReplayBuffer(20_000, n, 2, low, high)
    obs = demo_env.obs()
    for _ in range(100):  # 1600 expert steps, episodes ending at the goal or after 25 steps
        a = _straight_to_goal(obs)
        nxt, r, term, trunc, final = demo_env.step(a)
        expert.add(obs, a, final, r, term)
        obs = nxt
    scaler = ObservationScaler(np.zeros(2), np.full(2, 0.6))
    learner = GAILPPO(n, 2, low, high, scaler, GAILPPOConfig(
        ppo=PPOConfig(hidden=64, layers=2, minibatch_size=128, lr=1e-3, rollout_steps=t),
        # D must learn the direction of the action from the state, which takes it ~2000 steps on this
        # task alone (with 4 steps an iteration it keeps to what states tell apart, and the policy drifts).
        disc=DiscriminatorConfig(hidden=64, layers=2), disc_steps_per_iteration=50, disc_batch_size=128))

    def greedy(o):
        return learner.act(o, deterministic=True)

    before, best = (_episode_return(p, n, terminate=False) for p in (greedy, _straight_to_goal))
    env, roll = PointReach(e, n, seed=0, terminate=False), RolloutBuffer(t, e, n, 2)
    obs = env.obs()
    for _ in range(40):  # 40 x 32 x 16 = 20,480 env steps
        roll.reset()
        for _ in range(t):
            actions, extras = learner.explore(obs)
            nxt, _, term, trunc, final = env.step(actions)
            roll.add(obs=obs, actions=actions, reward=np.zeros((e, n)), terminated=term, truncated=trunc,
                     next_obs=final, **extras)
            obs = nxt
        stats = learner.update(roll, expert)
    after = _episode_return(greedy, n, terminate=False)
    assert before < -10 and best > -2.5, (before, best)
    # (torch seeds 0, 1, 2 reach -3.5, -3.0, -3.2; the expert -1.7, the untrained policy about -21)
    assert after > -6.0, (before, best, after, stats)

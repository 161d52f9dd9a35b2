"""MAIGDT: causal GPT, anti-causal hindsight encoder, window alignment, imitation, files."""
import numpy as np
import pytest
import torch

from fisher import make_env
from fisher.data.dataset import Dataset, record_dataset
from fisher.data.rollout import rollout
from fisher.learn.buffers import ObservationScaler, dataset_scaler, TrajectoryWindows, hindsight_window
from fisher.learn.checkpoint import save_checkpoint
from fisher.learn.gpt import GPT, KVCache
from fisher.learn.maigdt import MAIGDT, MAIGDTConfig, MAIGDTPolicy, load_maigdt, save_maigdt
from fisher.sim.record import EpisodeRecord

torch.set_num_threads(1)
LOW, HIGH = [0.0, -1.0], [2.4, 1.0]
SMALL = MAIGDTConfig(context=5, layers=2, embed=32, z_dim=8, dropout=0.0, lr=1e-3)


class StateExpert:
    """A synthetic expert whose action depends on the AUV's own observation (and its index)."""

    name = "state-expert"

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        v = 1.6 + 0.4 * np.tanh(obs[:, 0] / 20.0)
        w = np.where(np.arange(self.n) % 2 == 0, -0.4, 0.3)
        return np.stack([v, w], axis=1)


@pytest.fixture(scope="module")
def demos():
    return record_dataset(make_env("1", 2, sim="sim2"), StateExpert(), [0], scenario="1", expert="synthetic",
                          randomize=False, progress=False)


def _fake_dataset(lengths, n_agents=2, obs_dim=3):
    """Episodes with observations s_t = t (+ 1000 e + 100 i for identification), actions and rewards known."""
    eps = []
    for e, T in enumerate(lengths):
        obs = np.zeros((T + 1, n_agents, obs_dim), np.float32)
        obs[:] = (np.arange(T + 1)[:, None, None] + 1000 * e + 100 * np.arange(n_agents)[None, :, None])
        actions = np.stack([np.full((T, n_agents), 1.0), np.full((T, n_agents), 0.1 * e)], axis=-1)
        rewards = np.zeros((T, 3, n_agents))
        rewards[:, 0] = -np.arange(1, T + 1)[:, None]  # cooperative reward of step t: -(t + 1)

        class Rec:  # just what TrajectoryWindows reads
            pass
        r = Rec()
        r.extras, r.actions = {"observations": obs, "rewards_all_settings": rewards}, actions
        eps.append(r)
    return Dataset(eps, {"n_agents": n_agents, "obs_dim": obs_dim})


def _model(n_agents=2, obs_dim=3, config=SMALL, seed=0):
    torch.manual_seed(seed)
    scaler = ObservationScaler(np.zeros(obs_dim), np.ones(obs_dim))
    return MAIGDT(n_agents, obs_dim, LOW, HIGH, scaler, config).eval()


def test_gpt_is_causal_and_its_cache_matches_a_full_pass():
    torch.manual_seed(0)
    gpt = GPT(16, 2, 2, dropout=0.0).eval()
    x = torch.randn(3, 9, 16)
    y = gpt(x)
    x2 = x.clone()
    x2[:, 6] += torch.randn(3, 16)  # change token 6 (not by a constant: LayerNorm removes those)
    y2 = gpt(x2)
    assert torch.allclose(y[:, :6], y2[:, :6], atol=1e-6)
    assert not torch.allclose(y[:, 6], y2[:, 6], atol=1e-3)
    cache = KVCache()
    pieces = [gpt(x[:, :4], cache), gpt(x[:, 4:5], cache), gpt(x[:, 5:], cache)]
    assert cache.length == 9
    assert torch.allclose(torch.cat(pieces, 1), y, atol=1e-5)
    assert torch.allclose(gpt(x, last_only=True), y[:, -1:], atol=1e-5)


def test_policy_transformer_is_causal():
    model = _model()
    g = torch.Generator().manual_seed(1)
    z, s, a = torch.randn(2, 8, generator=g), torch.randn(2, 5, 3, generator=g), torch.rand(2, 5, 2, generator=g)
    agent = torch.tensor([0, 1])
    out = model.policy(z, s, a, agent)
    s2, a2 = s.clone(), a.clone()
    s2[:, 3] += 3.0  # a later state
    a2[:, 2] = 0.0  # a_2 is an input only from step 3 on
    out2 = model.policy(z, s2, a2, agent)
    assert torch.allclose(out[:, :3], out2[:, :3], atol=1e-6)
    assert not torch.allclose(out[:, 3], out2[:, 3], atol=1e-4)
    out3 = model.policy(z, s, a.clone().index_fill_(1, torch.tensor([4]), 0.3), agent)  # a_{L-1} is never read
    assert torch.allclose(out, out3, atol=1e-6)
    assert torch.allclose(model.policy(z, s, a, agent, last_only=True), out[:, -1:], atol=1e-5)


def test_encoder_is_anti_causal():
    model = _model()
    h = torch.randn(2, 5, 3)
    mask = torch.ones(2, 5, dtype=torch.bool)
    agent = torch.tensor([0, 1])
    out = model.encode_all(h, mask, agent)
    h2 = h.clone()
    h2[:, 2] += 3.0  # state at offset 2 feeds rows 0..2 only
    out2 = model.encode_all(h2, mask, agent)
    assert torch.allclose(out[:, 3:], out2[:, 3:], atol=1e-6)
    assert not torch.allclose(out[:, 2], out2[:, 2], atol=1e-4)
    assert not torch.allclose(out[:, 0], out2[:, 0], atol=1e-4)
    # Padding rows (mask False) never change any valid output.
    mask_short = mask.clone()
    mask_short[:, 3:] = False
    h3 = h.clone()
    h3[:, 3:] = 99.0
    a, b = model.encode_all(h, mask_short, agent), model.encode_all(h3, mask_short, agent)
    assert torch.allclose(a, b, atol=1e-6) and torch.all(a[:, 3:] == 0)


def test_windows_at_episode_start_middle_and_end_by_hand():
    K = 4
    wins = TrajectoryWindows(_fake_dataset([6, 3]), context=K, seed=0)
    assert len(wins) == (6 + 3) * 2
    w = wins.window(0, 1, 1)  # start: 2 valid steps
    assert w["length"] == 2 and w["mask"].tolist() == [True, True, False, False]
    assert w["states"][:, 0].tolist() == [100, 101, 0, 0]  # agent 1: s_t = 100 + t
    assert w["timesteps"].tolist() == [0, 1, 0, 0]
    assert w["returns_to_go"].tolist() == [-21, -20, 0, 0]  # sum of -(t'+1) for t' >= 0 (1) of 6 steps
    assert w["hindsight"][:, 0].tolist() == [101, 102, 103, 104] and w["hindsight_mask"].all()
    w = wins.window(0, 0, 4)  # middle: a full context, hindsight runs into s_T = s_6
    assert w["length"] == 4 and w["mask"].all() and w["timesteps"].tolist() == [1, 2, 3, 4]
    assert w["states"][:, 0].tolist() == [1, 2, 3, 4]
    assert w["hindsight"][:, 0].tolist() == [4, 5, 6, 0] and w["hindsight_mask"].tolist() == [True] * 3 + [False]
    w = wins.window(1, 0, 2)  # end of the 3-step episode 1
    assert w["states"][:, 0].tolist() == [1000, 1001, 1002, 0] and np.allclose(w["actions"][:3, 1], 0.1)
    assert w["returns_to_go"][:3].tolist() == [-6, -5, -3]
    assert w["hindsight"][:, 0].tolist() == [1002, 1003, 0, 0] and w["hindsight_mask"].sum() == 2
    with pytest.raises(ValueError):
        wins.window(1, 0, 3)  # step T has no action
    batch = wins.sample(7)
    assert batch["states"].shape == (7, K, 3) and batch["hindsight"].shape == (7, K, 3)
    assert batch["mask"].shape == (7, K) and batch["length"].shape == (7,)
    again = TrajectoryWindows(_fake_dataset([6, 3]), context=K, seed=0).sample(7)
    assert torch.equal(batch["states"], again["states"])  # seeded


def _with_corrections(ds, which):
    """``ds`` with the applied actions kept apart from the labels, the labels changed at ``which``:
    {episode: [(t, agent), ...]} (a DAgger dataset whose filter corrected those steps)."""
    for e, rec in enumerate(ds.episodes):
        rec.extras["applied_action"] = rec.actions.copy()
        for t, i in which.get(e, ()):
            rec.actions[t, i, 0] -= 0.5
    return ds


def test_corrected_windows_are_drawn_with_the_correction_weight():
    which = {0: [(1, 0), (4, 1)], 1: [(2, 1)]}  # 3 corrections among (6 + 3) steps x 2 agents
    n, f = 4000, 3 / 18
    for w in (1.0, 6.0):
        wins = TrajectoryWindows(_with_corrections(_fake_dataset([6, 3]), which), context=4, seed=1,
                                 correction_weight=w)
        assert wins.corrected_fraction == pytest.approx(f)
        b = wins.sample(n)
        cur = b["length"] - 1
        rows = torch.arange(n)
        changed = (b["actions"][rows, cur] != b["history_actions"][rows, cur]).any(-1)
        # A window is a correction exactly where the flat draw index says it is.
        marked = torch.tensor([bool(wins.corrected[e][t, i]) for e, t, i in zip(b["episode"], b["t"], b["agent"])])
        assert torch.equal(changed, marked)
        expected = w * f / (w * f + 1 - f)  # 1/6 uniform; 6/11 with w = 6
        assert abs(changed.float().mean().item() - expected) < 4 * (expected * (1 - expected) / n) ** 0.5, w
        drawn = {(int(e), int(t), int(i)) for e, t, i in zip(b["episode"], b["t"], b["agent"])}
        assert len(drawn) == 18  # every window can still be drawn
    # Without corrections the weight changes nothing: the same windows as uniform sampling.
    plain = TrajectoryWindows(_fake_dataset([6, 3]), context=4, seed=2).sample(50)
    weighted = TrajectoryWindows(_fake_dataset([6, 3]), context=4, seed=2, correction_weight=6.0).sample(50)
    assert torch.equal(plain["states"], weighted["states"])
    for bad in (0.5, float("nan"), True, 1000.0):
        with pytest.raises(ValueError, match=r"correction_weight must be a number in \[1, 1000\)"):
            TrajectoryWindows(_fake_dataset([6, 3]), context=4, correction_weight=bad)


def test_z_depends_on_demo_states_t_to_t_plus_k_minus_1_only():
    K, T, t = 5, 14, 6
    model = _model()
    rng = np.random.default_rng(0)
    demo = rng.normal(size=(T + 1, 2, 3)).astype(np.float32)
    pol = MAIGDTPolicy(model, demo)

    def z_at(d):
        p = MAIGDTPolicy(model, d)
        return model.encode(*p.hindsight(t), pol._agents)
    z = z_at(demo)
    for outside in (t - 1, t + K):
        d = demo.copy()
        d[outside] += 5.0
        assert torch.allclose(z_at(d), z, atol=1e-6), outside
    for inside in (t, t + K - 1):
        d = demo.copy()
        d[inside] += 5.0
        assert not torch.allclose(z_at(d), z, atol=1e-4), inside


def test_training_and_execution_windows_give_the_same_z():
    K, T = 5, 9
    model = _model()
    demo = np.random.default_rng(1).normal(size=(T + 1, 2, 3)).astype(np.float32)
    rewards = np.zeros((T, 3, 2))

    class Rec:
        extras = {"observations": demo, "rewards_all_settings": rewards}
        actions = np.zeros((T, 2, 2), np.float32)
    wins = TrajectoryWindows(Dataset([Rec()], {"n_agents": 2, "obs_dim": 3}), context=K)
    pol = MAIGDTPolicy(model, demo)
    for t in (0, 4, T - 2, T - 1):  # start, middle, and the padded end
        batch = {k: torch.from_numpy(np.stack([wins.window(0, i, t)[k] for i in range(2)])) for k in
                 ("hindsight", "hindsight_mask", "agent")}
        z_train = model.encode(batch["hindsight"], batch["hindsight_mask"], batch["agent"])
        assert torch.equal(z_train, model.encode(*pol.hindsight(t), pol._agents)), t
        assert torch.allclose(z_train, pol.z(t), atol=1e-6), t  # what act() reads: computed in one batch
    # Past the demonstration's end the last training window is held.
    late, last = pol.hindsight(T + 30), pol.hindsight(T - 1)
    assert torch.equal(model.encode(*late, pol._agents), model.encode(*last, pol._agents))
    assert torch.equal(pol.z(T + 30), pol.z(T - 1))
    assert hindsight_window(demo[:, 0], T - 1, K)[1].sum() == 2


def test_an_episode_recorded_under_a_demonstration_trains_on_the_drivers_inputs():
    """A DAgger episode (labels in ``actions``, the applied actions and the driver's demonstration in
    its extras): its windows' z input is the demonstration's window the driving policy read at each
    step, also past the demonstration's end and for an episode longer than it, and its action tokens
    are the applied actions; the labels stay the targets."""
    K, T, T_demo = 5, 14, 9  # the episode runs past the demonstration's end
    model = _model()
    rng = np.random.default_rng(3)
    demo = rng.normal(size=(T_demo + 1, 2, 3)).astype(np.float32)
    own = rng.normal(size=(T + 1, 2, 3)).astype(np.float32)
    labels, applied = rng.uniform(0, 1, (T, 2, 2)).astype(np.float32), rng.uniform(0, 1, (T, 2, 2)).astype(np.float32)

    class Rec:
        extras = {"observations": own, "rewards_all_settings": np.zeros((T, 3, 2)), "applied_action": applied,
                  "hindsight_observations": demo}
        actions = labels
    wins = TrajectoryWindows(Dataset([Rec()], {"n_agents": 2, "obs_dim": 3}), context=K)
    pol = MAIGDTPolicy(model, demo)
    for t in (0, 4, T_demo - 2, T_demo - 1, T_demo, T - 1):
        w = [wins.window(0, i, t) for i in range(2)]
        h, m = pol.hindsight(t)
        assert np.array_equal(np.stack([x["hindsight"] for x in w]), h.numpy()), t
        assert np.array_equal(np.stack([x["hindsight_mask"] for x in w]), m.numpy()), t
        L = min(t + 1, K)
        assert np.array_equal(w[1]["history_actions"][:L], applied[t - L + 1:t + 1, 1])
        assert np.array_equal(w[1]["actions"][:L], labels[t - L + 1:t + 1, 1])
        assert np.array_equal(w[0]["states"][:L], own[t - L + 1:t + 1, 0])  # the states stay the episode's
    # Without the extra the window is the episode's own future, as for expert data.
    plain = dict(Rec.extras)
    del plain["hindsight_observations"]
    Rec.extras = plain
    wins = TrajectoryWindows(Dataset([Rec()], {"n_agents": 2, "obs_dim": 3}), context=K)
    assert np.array_equal(wins.window(0, 0, 3)["hindsight"], own[3:3 + K, 0])
    Rec.extras = dict(plain, hindsight_observations=demo[:, :1])  # one AUV's states for a two-AUV episode
    with pytest.raises(ValueError, match="hindsight_observations"):
        TrajectoryWindows(Dataset([Rec()], {"n_agents": 2, "obs_dim": 3}), context=K)


def test_maigdt_imitates_a_synthetic_expert_and_acts_in_sim2(demos, tmp_path):
    torch.manual_seed(0)
    cfg = MAIGDTConfig(context=8, layers=2, embed=64, z_dim=8, dropout=0.0, lr=1e-3, batch_size=64)
    model = MAIGDT(2, 12, LOW, HIGH, dataset_scaler(demos), cfg)
    wins = TrajectoryWindows(demos, context=cfg.context, seed=0)
    probe = wins.sample(256)
    before = model.evaluate_loss(probe)
    for _ in range(200):
        model.update(wins.sample(cfg.batch_size))
    after = model.evaluate_loss(probe)
    print("maigdt action mse", before, after)
    assert after < 0.05 * before, (before, after)

    env = make_env("1", 2, sim="sim2")
    policy = MAIGDTPolicy(model, demos.episodes[0], name="maigdt")
    rec = rollout(env, policy, seed=5, record_observations=True)
    expert = StateExpert()
    expert.reset(env)
    want = np.stack([expert.act(o, None) for o in rec.extras["observations"][:-1]])
    err = np.abs(rec.actions - want)
    print("maigdt |action error| v, w", err[..., 0].mean(), err[..., 1].mean(), "steps", rec.n_steps)
    assert rec.n_steps > 20
    assert err[..., 0].mean() < 0.05 and err[..., 1].mean() < 0.05, err.mean(axis=(0, 1))

    path = save_maigdt(tmp_path / "m.safetensors", model, demonstration=demos.episodes[0])
    loaded, demo = load_maigdt(path)
    assert np.array_equal(demo, demos.episodes[0].extras["observations"])
    p2 = MAIGDTPolicy(loaded, demo)
    rec2 = rollout(env, p2, seed=5)
    assert np.array_equal(rec2.actions, rec.actions)


def test_load_rejects_mismatched_files(tmp_path):
    model = _model()
    path = save_maigdt(tmp_path / "m.safetensors", model)
    loaded, demo = load_maigdt(path)
    assert demo is None and loaded.config == SMALL
    # A model of another observation size cannot take these weights.
    from fisher.learn.checkpoint import load_checkpoint
    arrays, meta = load_checkpoint(path, "maigdt")
    bad = dict(meta, obs_dim=4)
    bad.pop("format"), bad.pop("format_version")
    save_checkpoint(tmp_path / "bad.safetensors", arrays, bad)
    with pytest.raises(ValueError, match="scaler of shape|shape"):
        load_maigdt(tmp_path / "bad.safetensors")
    cfg = dict(meta["config"], context=7)
    save_checkpoint(tmp_path / "bad2.safetensors", arrays, dict(bad, obs_dim=3, config=cfg))
    with pytest.raises(ValueError, match="shape"):
        load_maigdt(tmp_path / "bad2.safetensors")
    # A file from before history_weight existed loads (the shipped models are such files).
    older = {k: v for k, v in meta["config"].items() if k not in ("history_weight", "action_tokens")}
    save_checkpoint(tmp_path / "older.safetensors", arrays, dict(bad, obs_dim=3, config=older))
    assert load_maigdt(tmp_path / "older.safetensors")[0].config == SMALL
    save_checkpoint(tmp_path / "bad3.safetensors", arrays, dict(bad, obs_dim=3, config={"layers": 2}))
    with pytest.raises(ValueError, match="config fields"):
        load_maigdt(tmp_path / "bad3.safetensors")
    save_checkpoint(tmp_path / "other.safetensors", arrays, {"kind": "policy"})
    with pytest.raises(ValueError, match="expected 'maigdt'"):
        load_maigdt(tmp_path / "other.safetensors")
    with pytest.raises(ValueError, match="demonstration has"):
        MAIGDTPolicy(model, np.zeros((5, 3, 3), np.float32))


def test_policy_refuses_an_env_of_another_size():
    model = _model(obs_dim=12)
    pol = MAIGDTPolicy(model, np.zeros((5, 2, 12), np.float32))
    with pytest.raises(ValueError, match="N = 2"):
        pol.reset(make_env("1", 3, sim="sim2"))
    assert isinstance(EpisodeRecord, type)


def test_history_weight_adds_the_earlier_positions_and_only_them():
    """loss = MSE at the current step + w x MSE over the valid earlier positions (hand-computed from
    the policy's outputs); padding never counts; action_mse is the current step's alone."""
    import dataclasses
    wins = TrajectoryWindows(_fake_dataset([12, 3]), context=5, seed=0)
    batch = {k: torch.from_numpy(np.stack([wins.window(e, i, t)[k] for e, i, t in
                                           ((0, 0, 8), (0, 1, 2), (1, 0, 0), (1, 1, 2))]))
             for k in wins.window(0, 0, 0)}
    plain = _model()
    weighted = _model(config=dataclasses.replace(SMALL, history_weight=0.5))
    weighted.load_state_dict(plain.state_dict())
    with torch.no_grad():
        z = plain.encode(batch["hindsight"], batch["hindsight_mask"], batch["agent"])
        pred = plain.normalise_action(plain.policy(z, batch["states"], batch["actions"], batch["agent"]))
        err = ((pred - plain.normalise_action(batch["actions"])) ** 2).mean(-1).numpy()  # (4, 5)
        lengths = batch["length"].numpy()
        current = np.mean([err[b, L - 1] for b, L in enumerate(lengths)])
        earlier = [err[b, j] for b, L in enumerate(lengths) for j in range(L - 1)]  # 4 + 2 + 0 + 2 positions
        assert len(earlier) == 8
        t0, t1 = plain.loss_terms(batch), weighted.loss_terms(batch)
    assert t0["loss"].item() == pytest.approx(current, rel=1e-5)
    assert t1["action_mse"].item() == pytest.approx(current, rel=1e-5)
    assert t1["loss"].item() == pytest.approx(current + 0.5 * np.mean(earlier), rel=1e-5)
    # A padded action is no label: changing it leaves the loss alone.
    padded = dict(batch, actions=batch["actions"].clone())
    padded["actions"][2, 3] += 0.7  # window (1, 0, 0) has one valid position
    with torch.no_grad():
        assert weighted.loss_terms(padded)["loss"].item() == pytest.approx(t1["loss"].item(), rel=1e-6)
    with pytest.raises(ValueError, match="history_weight"):
        MAIGDTConfig(history_weight=-0.1)


def test_update_steps_on_the_history_term_only_where_there_are_earlier_positions():
    """The step minimises ``loss`` (current + W x history), not the logged current-step MSE: from the
    same weights, W changes the step on windows with earlier positions and not on one-step windows."""
    import dataclasses
    wins = TrajectoryWindows(_fake_dataset([12]), context=5, seed=0)

    def batch(points):
        return {k: torch.from_numpy(np.stack([wins.window(0, i, t)[k] for i, t in points])) for k in
                wins.window(0, 0, 0)}
    after = {}
    for w in (0.0, 0.5):
        for kind, b in (("history", batch([(0, 8), (1, 6)])), ("one step", batch([(0, 0), (1, 0)]))):
            m = _model(config=dataclasses.replace(SMALL, history_weight=w))
            m.update(b)
            after[w, kind] = torch.cat([p.detach().flatten() for p in m.parameters()])
    assert not torch.allclose(after[0.0, "history"], after[0.5, "history"])
    assert torch.equal(after[0.0, "one step"], after[0.5, "one step"])


def test_without_action_tokens_the_policy_reads_states_only_and_stays_causal(tmp_path):
    import dataclasses
    stateful = _model(config=dataclasses.replace(SMALL, action_tokens=False))
    assert stateful.emb_action is None
    g = torch.Generator().manual_seed(2)
    z, s, a = torch.randn(2, 8, generator=g), torch.randn(2, 5, 3, generator=g), torch.rand(2, 5, 2, generator=g)
    agent = torch.tensor([0, 1])
    out = stateful.policy(z, s, a, agent)
    assert out.shape == (2, 5, 2)
    assert torch.allclose(stateful.policy(z, s, torch.rand(2, 5, 2, generator=g), agent), out, atol=1e-6)
    s2 = s.clone()
    s2[:, 3] += 3.0
    out2 = stateful.policy(z, s2, a, agent)
    assert torch.allclose(out[:, :3], out2[:, :3], atol=1e-6) and not torch.allclose(out[:, 3], out2[:, 3], atol=1e-4)
    assert torch.allclose(stateful.policy(z, s, a, agent, last_only=True), out[:, -1:], atol=1e-5)
    # The paper's tokens do read the past actions (so the check above can fail).
    paper = _model()
    assert not torch.allclose(paper.policy(z, s, torch.rand(2, 5, 2, generator=g), agent), paper.policy(z, s, a, agent))
    # Files keep the choice; execution acts the same after a round trip.
    demo = np.random.default_rng(0).normal(size=(9, 2, 3)).astype(np.float32)
    loaded, _ = load_maigdt(save_maigdt(tmp_path / "m.safetensors", stateful, demo))
    assert loaded.config.action_tokens is False
    obs = np.random.default_rng(1).normal(size=(6, 2, 3))
    p1, p2 = MAIGDTPolicy(stateful, demo), MAIGDTPolicy(loaded, demo)
    np.testing.assert_allclose([p1.act(o) for o in obs], [p2.act(o) for o in obs], atol=1e-6)
    with pytest.raises(ValueError, match="action_tokens must be True or False"):
        MAIGDTConfig(action_tokens=1)


def test_the_defaults_are_the_gdt_references_and_the_model_is_built_with_them():
    cfg = MAIGDTConfig()
    assert (cfg.context, cfg.layers, cfg.heads, cfg.embed, cfg.z_dim, cfg.dropout) == (20, 3, 1, 128, 16, 0.1)
    assert (cfg.lr, cfg.weight_decay, cfg.batch_size, cfg.grad_clip) == (1e-4, 1e-4, 64, 0.25)
    assert (cfg.history_weight, cfg.action_tokens) == (0.0, True)  # the paper's MAIGDT
    model = MAIGDT(2, 12, [0.0, -1.0], [2.4, 1.0], ObservationScaler(np.zeros(12), np.ones(12)))
    for trunk in (model.gpt, model.enc_gpt):  # policy transformer and hindsight encoder alike
        assert len(trunk.blocks) == 3
        assert all(b.attn.heads == 1 for b in trunk.blocks)
        assert {m.p for m in trunk.modules() if isinstance(m, torch.nn.Dropout)} == {0.1}
    assert model.emb_state.out_features == 128 and model.enc_head.out_features == 16
    assert model.pos.num_embeddings == 20
    (group,) = model.opt.param_groups
    assert isinstance(model.opt, torch.optim.AdamW) and (group["lr"], group["weight_decay"]) == (1e-4, 1e-4)

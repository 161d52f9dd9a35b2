"""Agent-batched networks, spectral norm, the discriminator's penalty and reward."""
import numpy as np
import pytest
import torch

from fisher.learn.discriminator import Discriminator, DiscriminatorConfig
from fisher.learn.networks import BatchedLinear, BatchedMLP, SquashedGaussianActor, TwinCritic


def test_batched_mlp_equals_each_member_run_alone():
    torch.manual_seed(0)
    net = BatchedMLP(3, 5, 2, hidden=16, layers=3)
    x = torch.randn(3, 7, 5)
    out = net(x)
    for g in range(3):
        h = x[g]
        for k, layer in enumerate(net.layers):
            h = h @ layer.weight[g] + layer.bias[g]
            if k < len(net.layers) - 1:
                h = torch.relu(h)
        torch.testing.assert_close(out[g], h)


def test_members_do_not_share_weights():
    torch.manual_seed(0)
    net = BatchedMLP(2, 4, 1, hidden=8)
    x = torch.randn(1, 6, 4).expand(2, 6, 4)
    out = net(x)
    assert not torch.allclose(out[0], out[1])  # same input, different members
    net.layers[0].weight.data[1] = net.layers[0].weight.data[0]
    for layer in net.layers:
        layer.weight.data[1], layer.bias.data[1] = layer.weight.data[0], layer.bias.data[0]
    out = net(x)
    torch.testing.assert_close(out[0], out[1])


def test_spectral_norm_keeps_the_largest_singular_value_at_one():
    torch.manual_seed(0)
    layer = BatchedLinear(3, 20, 30, spectral_norm=True)
    layer.weight.data *= torch.tensor([10.0, 0.1, 3.0])[:, None, None]
    for _ in range(30):  # one power iteration per optimiser step
        layer.power_iteration_()
    sigma = torch.linalg.matrix_norm(layer.effective_weight(), ord=2)
    torch.testing.assert_close(sigma, torch.ones(3), atol=1e-3, rtol=0)
    raw = torch.linalg.matrix_norm(layer.weight, ord=2)
    assert raw[0] > 5 and raw[1] < 0.5  # the raw weights are far from 1: the normalisation did it


def test_actor_stays_in_the_action_box_and_critics_are_twins():
    torch.manual_seed(0)
    low, high = [0.0, -1.0], [2.4, 1.0]
    actor = SquashedGaussianActor(2, 6, 2, low, high, hidden=16)
    a, logp, mean = actor(torch.randn(2, 500, 6) * 5)
    assert a.shape == (2, 500, 2) and logp.shape == (2, 500)
    assert (a[..., 0] >= 0).all() and (a[..., 0] <= 2.4).all() and (a[..., 1].abs() <= 1).all()
    assert torch.isfinite(logp).all()
    np.testing.assert_allclose(actor.normalise_action(torch.tensor([[0.0, -1.0], [2.4, 1.0]])).numpy(),
                               [[-1, -1], [1, 1]], atol=1e-6)
    q = TwinCritic(2, 8, hidden=16)(torch.randn(2, 9, 8))
    assert q.shape == (2, 2, 9) and not torch.allclose(q[0], q[1])


def _linear_disc(weight_norm: float) -> Discriminator:
    """A one-layer (linear) centralised D whose weight has the given norm."""
    d = Discriminator(2, 3, 1, DiscriminatorConfig(layers=1))
    w = torch.randn(8)
    d.net.layers[0].weight.data[0, :, 0] = weight_norm * w / w.norm()
    return d


def test_gradient_penalty_is_zero_for_a_1_lipschitz_line_and_positive_otherwise():
    torch.manual_seed(1)
    xe, xp = torch.randn(1, 64, 8), torch.randn(1, 64, 8)
    assert _linear_disc(1.0).gradient_penalty(xe, xp).item() == pytest.approx(0.0, abs=1e-10)
    assert _linear_disc(2.0).gradient_penalty(xe, xp).item() == pytest.approx(1.0, abs=1e-6)
    assert _linear_disc(0.5).gradient_penalty(xe, xp).item() == pytest.approx(0.25, abs=1e-6)


def test_reward_is_the_discriminator_logit():
    torch.manual_seed(2)
    for centralised in (True, False):
        d = Discriminator(3, 5, 2, DiscriminatorConfig(centralised=centralised, hidden=16))
        obs, act = torch.randn(3, 10, 5), torch.rand(3, 10, 2) * 2 - 1
        r = d.reward(obs, act)
        assert r.shape == (3, 10)
        p = torch.sigmoid(d.logits(d.inputs(obs, act)))
        torch.testing.assert_close(r, (torch.log(p) - torch.log1p(-p)).expand(3, -1), atol=1e-4, rtol=1e-4)
        if centralised:  # one score for the team: every agent gets it
            torch.testing.assert_close(r[0], r[2])
            # and it depends on every agent's input
            obs2 = obs.clone()
            obs2[2] += 1.0
            assert not torch.allclose(d.reward(obs2, act)[0], r[0])
        else:  # D_i(s_i, a_i): agent 0's reward ignores agent 2's input
            obs2 = obs.clone()
            obs2[2] += 1.0
            torch.testing.assert_close(d.reward(obs2, act)[0], r[0])


def test_discriminator_learns_to_separate():
    torch.manual_seed(3)
    d = Discriminator(2, 4, 2, DiscriminatorConfig(hidden=32))
    expert = (torch.randn(2, 128, 4) + 1.5, torch.zeros(2, 128, 2))
    policy = (torch.randn(2, 128, 4) - 1.5, torch.zeros(2, 128, 2))
    for _ in range(150):
        out = d.update(policy, expert)
    assert out["disc_accuracy"] > 0.95
    assert (d.reward(*expert).mean() > 1.0) and (d.reward(*policy).mean() < -1.0)


def _absorbing_world(seed=4):
    """Scaled obs (N, B, D + 1): expert states around +1.5 in every feature, a drifting policy's
    around -1.5, and 2 of the policy's 256 rows the absorbing state (zeros: the expert's mean,
    indicator 1), as in a replay buffer where a termination leaves one self-loop row."""
    g = torch.Generator().manual_seed(seed)
    n, b, d = 2, 256, 4
    expert = torch.cat([torch.randn(n, b, d, generator=g) * 0.3 + 1.5, torch.zeros(n, b, 1)], dim=-1)
    policy = torch.cat([torch.randn(n, b, d, generator=g) * 0.3 - 1.5, torch.zeros(n, b, 1)], dim=-1)
    policy[:, :2] = torch.cat([torch.zeros(d), torch.ones(1)])
    actions = torch.zeros(n, b, 2)
    return (policy, actions), (expert, actions)


def _trained(config, seed=4, steps=300):
    torch.manual_seed(seed)
    d = Discriminator(2, 5, 2, config)
    policy, expert = _absorbing_world(seed)
    for _ in range(steps):
        d.update(policy, expert)
    r = d.reward(*policy)[0]
    return r[:2].mean().item(), r[2:].mean().item()  # absorbing, real policy states


def test_the_absorbing_state_is_rated_below_the_states_a_drifting_policy_visits():
    # With DAC's plain recipe the absorbing state (the expert's mean, indicator 1) sits next to
    # the expert's states for a near-1-Lipschitz D and is rated above the policy's own states,
    # so terminating pays; with room (indicator x5) and the tail's weight (x100) it does not.
    plain_abs, plain_real = _trained(DiscriminatorConfig(hidden=32, absorbing_indicator=1.0, absorbing_weight=1.0))
    assert plain_abs > plain_real
    fixed_abs, fixed_real = _trained(DiscriminatorConfig(hidden=32))
    assert fixed_abs < fixed_real - 1.0

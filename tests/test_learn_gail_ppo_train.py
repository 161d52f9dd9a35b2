"""GAIL+PPO through the training loop: iterations on whole rollouts, exact resume, a loadable policy."""
import numpy as np
import pytest

from fisher import make_env
from fisher.data.dataset import record_dataset
from fisher.learn import train as train_module
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.discriminator import DiscriminatorConfig
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.gail_ppo import GAILPPOConfig
from fisher.learn.policy import load_policy
from fisher.learn.ppo import PPOConfig
from fisher.learn.train import TrainConfig, train
from fisher.policies import make_policy
from resume_check import comparable, interrupted_then_resumed

REFERENCE = NormalisedReward(random=-3000.0, expert=-50.0)


class _Constant:
    name = "constant"

    def reset(self, env):
        self.n = env.n_agents

    def act(self, obs, world):
        return np.tile([2.0, -0.5], (self.n, 1))


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "constant.npz"
    record_dataset(make_env("1", 2, sim="sim2"), _Constant(), [0], scenario="1", expert="pursuit", randomize=False,
                   path=path, progress=False)
    return path


def _quick():
    learner = GAILPPOConfig(ppo=PPOConfig(hidden=16, rollout_steps=64, epochs=2, minibatch_size=64),
                            disc=DiscriminatorConfig(hidden=16), disc_steps_per_iteration=2, disc_batch_size=64)
    cfg = TrainConfig(episodes=4, n_envs=4, eval_every=2, checkpoint_every=2, eval_episodes=1, randomize=False)
    return learner, cfg


def test_gail_ppo_resumes_to_the_same_numbers_and_saves_a_policy(demos, tmp_path, monkeypatch):
    learner, cfg = _quick()
    full = train(learner, cfg, demos, tmp_path / "full", reference=REFERENCE, progress=False)
    assert full[-1]["episode"] >= 4
    # Evaluations fall on iteration boundaries: env steps are whole rollouts.
    assert all(r["env_steps"] % (64 * 4) == 0 for r in full)
    assert np.isfinite(full[-1]["disc_loss"]) and np.isnan(full[-1]["critic_loss"])

    def at_cut():
        _, meta = load_checkpoint(tmp_path / "cut" / "checkpoint.safetensors", "training")
        assert meta["algorithm"] == "gail-ppo" and meta["counters"]["episodes"] < full[-1]["episode"]

    resumed = interrupted_then_resumed(
        monkeypatch, train_module, lambda: train(learner, cfg, demos, tmp_path / "cut", reference=REFERENCE,
                                                 progress=False),
        lambda: train(None, None, None, tmp_path / "cut", resume=True, progress=False), at_cut)
    assert comparable(resumed) == comparable(full)
    policy = load_policy(tmp_path / "cut")
    assert policy.meta["algorithm"] == "gail-ppo"
    assert make_policy(f"gail-ppo:{tmp_path / 'cut'}").name.startswith("gail-ppo:")


def test_gail_ppo_takes_no_behaviour_cloning(demos, tmp_path):
    learner, cfg = _quick()
    import dataclasses
    with pytest.raises(ValueError, match="bc_steps"):
        train(learner, dataclasses.replace(cfg, bc_steps=5), demos, tmp_path / "x", reference=REFERENCE,
              progress=False)

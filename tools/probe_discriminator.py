"""What does a MADAC run's discriminator tell apart?  ``python tools/probe_discriminator.py RUN``.

Loads the run's checkpoint and prints D's reward (the logit) on 4096 samples each of:
expert (s, a); replay (s, a); replay states with the actor's mean and with a fresh
sampled action; expert states with the actor's mean; absorbing replay rows.  If the
replay states score low whatever the action, D separates by the states the policy
visits (not by its exploration noise).  Also the actor's mean against the expert's
action at expert states (RMS, normalised action units in [-1, 1]), and D's reward and
the critics' Q against the commanded speed, on replay and expert states.
"""
import sys
from pathlib import Path

import torch

from fisher.data.dataset import load_dataset
from fisher.learn.checkpoint import load_checkpoint
from fisher.learn.evaluate import NormalisedReward
from fisher.learn.train import CHECKPOINT_FILE, CHECKPOINT_KIND, _run_class, config_from_json


def main(run: str) -> None:
    torch.set_num_threads(1)
    arrays, meta = load_checkpoint(Path(run) / CHECKPOINT_FILE, CHECKPOINT_KIND)
    lcfg, cfg = config_from_json(meta["config"])
    state = _run_class(lcfg)(lcfg, cfg, load_dataset(meta["demos"]["path"]), NormalisedReward(**meta["reference"]))
    state.restore(arrays, meta, run)
    learner = state.learner
    torch.manual_seed(0)
    with torch.no_grad():
        raw_p, raw_e = state.replay.sample(4096), state.expert.sample(4096)  # (N, B, D + 1)
        real_p, real_e = raw_p["obs"][..., -1].amax(0) < 0.5, raw_e["obs"][..., -1].amax(0) < 0.5
        pb, eb = learner._scaled(raw_p), learner._scaled(raw_e)
        norm = learner.sac.actor.normalise_action

        def reward(obs, act):
            return learner.disc.reward(obs, norm(act)).mean(0)
        sample_p, _, mean_p = learner.sac.actor(pb["obs"])
        _, _, mean_e = learner.sac.actor(eb["obs"])
        rows = {"expert (s, a)": reward(eb["obs"], eb["actions"])[real_e],
                "replay (s, a)": reward(pb["obs"], pb["actions"])[real_p],
                "replay s, actor mean": reward(pb["obs"], mean_p)[real_p],
                "replay s, actor sample": reward(pb["obs"], sample_p)[real_p],
                "expert s, actor mean": reward(eb["obs"], mean_e)[real_e],
                "replay absorbing": reward(pb["obs"], pb["actions"])[~real_p]}
        print(f"{run}: episode {meta['counters']['episodes']}")
        for name, r in rows.items():
            if r.numel():
                print(f"  D reward, {name:24s} n={r.numel():5d} mean {r.mean().item():6.2f} "
                      f"median {r.median().item():6.2f}")
        err = (norm(mean_e) - norm(eb["actions"]))[:, real_e].reshape(-1, 2)
        print("  actor mean - expert action at expert states, RMS [v, w]:", err.pow(2).mean(0).sqrt().numpy().round(3))
        # What the actor is pulled towards in speed: D's reward and the critics' min Q with every
        # agent's commanded speed set to v (turn rate: the actor's), on both kinds of states.
        for label, b, real, mean in (("replay", pb, real_p, mean_p), ("expert", eb, real_e, mean_e)):
            obs = b["obs"][:, real]
            print(f"  {label} states: data speed {b['actions'][:, real][..., 0].mean().item():.2f} m/s, "
                  f"actor mean speed {mean[:, real][..., 0].mean().item():.2f} m/s")
            for v in (0.0, 0.6, 1.2, 1.8, 2.4):
                a = mean[:, real].clone()
                a[..., 0] = v
                q = learner.sac.critic(learner.sac.critic_input(obs, a)).min(0).values.mean().item()
                print(f"    speed {v:.1f} m/s: D reward {learner.disc.reward(obs, norm(a)).mean().item():7.2f}, "
                      f"Q {q:8.2f}")


if __name__ == "__main__":
    main(sys.argv[1])

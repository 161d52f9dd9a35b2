"""Does DART-style data (Laskey et al. 2017: execute the expert's action plus noise, label each visited state
with the expert's clean action) make a reactive imitator of APF safe in scenario 4, N = 2?

The expert is sim2sim APF (make_policy("apf")): its tracker follows the APF plan of sim1 from the live sim2 state,
so after a perturbation its clean action is a recovery back to the plan.  Collect EPISODES episodes (seeds 0..)
with Gaussian noise of SIGMA times the action box's half range added to the executed action (0: plain demos),
fit the bc_apf_s4.py MLP (256-256, MSE, batch 256) for STEPS steps, score it on the diagnosis's held-out layouts
200000..200009.  One JSON line.

python results/table2_diagnosis/dart_bc.py SIGMA EPISODES STEPS   (as run: runs/dart_apf_s4.py; the library's
fisher.experts.dart.NoisyExpert and `fisher demos --action-noise` do the same with noise seeded per episode)"""
import json
import sys
import time

import numpy as np
import torch
import torch.nn as nn

torch.set_num_threads(1)
torch.manual_seed(0)
from fisher.data.rollout import rollout  # noqa: E402
from fisher.eval.metrics import metrics  # noqa: E402
from fisher.policies import make_policy  # noqa: E402
from fisher.sim.env import make_env  # noqa: E402

sigma, episodes, steps = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
t0 = time.time()
env = make_env("4", 2, sim="sim2", randomize=True)
space = env.action_space(env.possible_agents[0])
low, high = np.asarray(space.low, float), np.asarray(space.high, float)
rng = np.random.default_rng(0)


class NoisyExpert:
    """Records (obs, clean expert action); executes the action plus noise, clipped to the box."""
    name = "apf-dart"

    def __init__(self):
        self.inner, self.X, self.Y = make_policy("apf"), [], []

    def reset(self, env):
        self.inner.reset(env)

    def act(self, obs, world):
        a = np.asarray(self.inner.act(obs, world), float)
        self.X.append(np.asarray(obs, np.float32).copy())
        self.Y.append(a.astype(np.float32).copy())
        return np.clip(a + sigma * (high - low) / 2 * rng.standard_normal(a.shape), low, high)


expert = NoisyExpert()
collect = [rollout(env, expert, seed=s) for s in range(episodes)]
X, Y = np.concatenate(expert.X), np.concatenate(expert.Y)
X, Y = X.reshape(-1, X.shape[-1]), Y.reshape(-1, 2)
t_collect = time.time() - t0
mu, sd, am, asd = X.mean(0), X.std(0) + 1e-6, Y.mean(0), Y.std(0) + 1e-6
Xt, Yt = torch.tensor((X - mu) / sd), torch.tensor((Y - am) / asd)
net = nn.Sequential(nn.Linear(X.shape[1], 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 2))
opt = torch.optim.Adam(net.parameters(), 3e-4)
for k in range(steps):
    i = torch.randint(len(Xt), (256,))
    loss = ((net(Xt[i]) - Yt[i]) ** 2).mean()
    opt.zero_grad()
    loss.backward()
    opt.step()


class BC:
    name = "bc"

    def reset(self, env):
        pass

    def act(self, obs, world=None):
        with torch.no_grad():
            return net(torch.tensor(((obs - mu) / sd).astype(np.float32))).numpy() * asd + am


recs = [rollout(env, BC(), seed=s) for s in range(200000, 200010)]
ms = [metrics(r) for r in recs]
cm = [metrics(r) for r in collect]
print(json.dumps({"sigma": sigma, "episodes": episodes, "steps": steps, "samples": len(X),
                  "collect_danger_time_s_mean": round(float(np.mean([m["danger_time_s"] for m in cm])), 2),
                  "collect_full": sum(r.termination_reason == "time_limit" for r in collect),
                  "final_mse_scaled": float(loss), "collect_s": round(t_collect), "total_s": round(time.time() - t0),
                  "reasons": [r.termination_reason for r in recs],
                  "danger_time_s": [round(m["danger_time_s"], 1) for m in ms],
                  "min_distance_mean": [round(m["min_distance_mean"], 2) for m in ms],
                  "min_obstacle_distance": [round(m["min_obstacle_distance"], 2) for m in ms]}), flush=True)

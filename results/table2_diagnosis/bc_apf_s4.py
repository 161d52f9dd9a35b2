"""Table II diagnosis 3: a reactive BC MLP (as bc.py: 256-256, per-AUV obs -> action, MSE, 4000 steps of 256) on the
10 APF demonstrations of scenario 4 (N = 2) instead of the MADAC dataset; the six metrics on the held-out layouts
200000..200009.  Does imitating APF itself keep out of the danger zone?

python runs/bc_apf_s4.py DATASET [STEPS]"""
import json
import sys

import numpy as np
import torch
import torch.nn as nn

torch.set_num_threads(1)
torch.manual_seed(0)
from fisher.data.dataset import load_dataset  # noqa: E402
from fisher.data.rollout import rollout  # noqa: E402
from fisher.eval.metrics import metrics  # noqa: E402
from fisher.sim.env import make_env  # noqa: E402

path, steps = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 4000
X, Y = [], []
for e in load_dataset(path).episodes:
    o = e.extras["observations"]
    X.append(o[:-1].reshape(-1, o.shape[-1]))
    Y.append(e.actions.reshape(-1, 2))
X, Y = np.concatenate(X).astype(np.float32), np.concatenate(Y).astype(np.float32)
mu, sd, am, asd = X.mean(0), X.std(0) + 1e-6, Y.mean(0), Y.std(0)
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


env = make_env("4", 2, sim="sim2", randomize=True)
recs = [rollout(env, BC(), seed=s) for s in range(200000, 200010)]
ms = [metrics(r) for r in recs]
print(json.dumps({"data": path, "samples": len(X), "final_mse_scaled": float(loss),
                  "reasons": [r.termination_reason for r in recs],
                  "danger_time_s": [round(m["danger_time_s"], 1) for m in ms],
                  "min_distance_mean": [round(m["min_distance_mean"], 2) for m in ms],
                  "min_obstacle_distance": [round(m["min_obstacle_distance"], 2) for m in ms]}), flush=True)

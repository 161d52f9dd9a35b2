"""Diagnosis: a reactive BC MLP (256-256, per-AUV obs -> action, MSE) on table2 expert datasets, on held-out layouts."""
import sys
import numpy as np, torch, torch.nn as nn
torch.set_num_threads(1); torch.manual_seed(0)
from fisher.data.dataset import load_dataset
from fisher.data.rollout import rollout
from fisher.learn.evaluate import record_return
from fisher.sim.env import make_env

n, scen = int(sys.argv[1]), sys.argv[2].split(",")
steps = int(sys.argv[3]); seeds = [int(s) for s in sys.argv[4].split(",")]
X, Y = [], []
for s in scen:
    for e in load_dataset(f"runs/table2/datasets/expert_s{s}_n{n}.npz").episodes:
        X.append(e.extras["observations"][:-1].reshape(-1, e.extras["observations"].shape[-1])); Y.append(e.actions.reshape(-1, 2))
X, Y = np.concatenate(X).astype(np.float32), np.concatenate(Y).astype(np.float32)
mu, sd = X.mean(0), X.std(0) + 1e-6
am, asd = Y.mean(0), Y.std(0)
Xt, Yt = torch.tensor((X - mu) / sd), torch.tensor((Y - am) / asd)
net = nn.Sequential(nn.Linear(X.shape[1], 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 2))
opt = torch.optim.Adam(net.parameters(), 3e-4)
for k in range(steps):
    i = torch.randint(len(Xt), (256,))
    loss = ((net(Xt[i]) - Yt[i]) ** 2).mean()
    opt.zero_grad(); loss.backward(); opt.step()
print("samples", len(X), "final mse (scaled)", float(loss))
class BC:
    name = "bc"
    def reset(self, env): pass
    def act(self, obs, world=None):
        with torch.no_grad():
            return net(torch.tensor(((obs - mu) / sd).astype(np.float32))).numpy() * asd + am
env = make_env("4", n, sim="sim2", randomize=True)
for s in seeds:
    rec = rollout(env, BC(), seed=s)
    print(s, rec.n_steps, env.max_steps, rec.termination_reason, round(record_return(rec, env.max_steps)), flush=True)

import json, sys, time
import numpy as np
from fisher.learn.maigdt import load_maigdt, MAIGDTPolicy
from fisher.data.dataset import load_dataset
from fisher.sim.env import make_env
from fisher.data.rollout import rollout
from fisher.eval.metrics import metrics
import torch; torch.set_num_threads(1)
run, demo_file, n, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
model, _ = load_maigdt(run + "/policy.safetensors")
demo = load_dataset(demo_file).episodes[0]
rows = []
for seed in list(range(100000, 100003)) + list(range(200000, 200020)):
    t = time.time()
    pol = MAIGDTPolicy(model, demo, name="maigdt")
    rec = rollout(make_env("1", n, sim="sim2", randomize=True), pol, seed=seed)
    m = metrics(rec); m = {k: (float(v) if np.isscalar(v) else None) for k, v in m.items()}
    m.update(seed=seed, reason=rec.termination_reason, wall_s=time.time() - t)
    rows.append(m); print(json.dumps(m), flush=True)
json.dump(rows, open(out, "w"), indent=1)

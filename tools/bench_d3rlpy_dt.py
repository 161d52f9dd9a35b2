"""Training steps per second of d3rlpy's Decision Transformer at the sizes of fisher's DT and MAIGDT.

Not a fisher dependency: run it in an environment that has d3rlpy (``pip install d3rlpy``), e.g.
``python tools/bench_d3rlpy_dt.py --threads 1``.  Same shapes as benchmarks/test_bench_maigdt.py:
observations of 20 dims (N = 4: 4N + 4), 2-dim actions, 300-step episodes, batch 64, context
K = 20, 3 layers, 1 head, 128-dim embeddings (a one-layer 128-unit observation encoder), dropout
0.1, lr 1e-4, gradient clip 0.25.  A step is d3rlpy's own (sampling the batch and one update),
timed over ``--steps`` steps after ``--warmup`` steps.
"""
import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=5)
    args = ap.parse_args()
    import d3rlpy
    import torch
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    episodes, T, D = 16, 300, 20
    obs = rng.normal(size=(episodes * T, D)).astype(np.float32)
    act = rng.uniform(-1, 1, size=(episodes * T, 2)).astype(np.float32)
    rew = rng.normal(size=(episodes * T, 1)).astype(np.float32)
    term = np.zeros(episodes * T)
    timeouts = np.zeros(episodes * T)
    timeouts[T - 1::T] = 1.0
    dataset = d3rlpy.dataset.MDPDataset(obs, act, rew, term, timeouts=timeouts)
    dt = d3rlpy.algos.DecisionTransformerConfig(
        batch_size=64, context_size=20, num_heads=1, num_layers=3, learning_rate=1e-4,
        encoder_factory=d3rlpy.models.VectorEncoderFactory(hidden_units=[128]),
        optim_factory=d3rlpy.optimizers.AdamWFactory(weight_decay=1e-4, clip_grad_norm=0.25),
        max_timestep=T + 1).create(device="cpu:0")
    dt.build_with_dataset(dataset)
    n_steps = args.warmup + args.steps
    marks = []

    def callback(algo, epoch, total_step):
        marks.append(time.perf_counter())
    dt.fit(dataset, n_steps=n_steps, n_steps_per_epoch=n_steps, show_progress=False, save_interval=10 ** 9,
           callback=callback, logger_adapter=d3rlpy.logging.NoopAdapterFactory())
    rate = args.steps / (marks[-1] - marks[args.warmup - 1])
    print(f"d3rlpy {d3rlpy.__version__} DecisionTransformer, {args.threads} thread(s): {rate:.2f} training steps/s "
          f"(batch 64, K = 20, 3 layers, 1 head, 128 dims)")


if __name__ == "__main__":
    main()

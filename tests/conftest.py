"""Test-session settings shared by every test file."""

import os

# Under pytest-xdist each worker is its own process on its own core: one torch thread each,
# so two workers do not fight over two cores (a test that wants more threads sets them itself).
if os.environ.get("PYTEST_XDIST_WORKER"):
    import torch

    torch.set_num_threads(1)

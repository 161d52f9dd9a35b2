"""linearize caches the Jacobian Function per model Function: a model built, used and
freed must not hand its Jacobians to the next model that happens to get the same id()."""
import dataclasses

import numpy as np

from fisher.dynamics.fossen import fossen_model
from fisher.dynamics.linearize import linearize
from fisher.dynamics.params import REMUS100


def test_linearize_is_not_fooled_by_a_reused_id():
    no_munk = dataclasses.replace(REMUS100, y_vdot_kg=REMUS100.x_udot_kg)  # m22 = m11: stable straight running
    x, tau = [0, 0, 0, 1.5, 0, 0], [16.1, 0.0]
    wrong = []
    # Fresh, short-lived models in runs of each kind: CPython soon reuses a freed object's id.
    for i in range(160):
        params = REMUS100 if (i // 40) % 2 else no_munk
        A, _ = linearize(fossen_model(params), x, tau)
        unstable = np.linalg.eigvals(A[3:, 3:]).real.max() > 0
        if unstable != (params is REMUS100):
            wrong.append(i)
    assert not wrong, f"Jacobians of another model at calls {wrong}"

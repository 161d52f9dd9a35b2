"""The sim2sim expert (APF planned in sim1, tracked in sim2) reproduces the
paper's expert figures on scenarios 1-4 (SPEC.md): E(min-distance) within 1 m
of 12 m, consistency within 3 % of 100.1 / 150.2 / 200.2, no danger time, no
collision, target never lost."""
import numpy as np
import pytest

from fisher import make_env
from fisher.eval.metrics import metrics
from fisher.data.rollout import rollout
from fisher.experts.apf import APFPolicy
from fisher.experts.sim2sim import Sim2SimPolicy

PAPER_CONSISTENCY = {2: 100.1, 3: 150.2, 4: 200.2}


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("scenario", ["1", "2", "3", "4"])
def test_sim2sim_apf_meets_the_expert_figures_in_sim2(scenario, n):
    rec = rollout(make_env(scenario, n, sim="sim2"), Sim2SimPolicy(APFPolicy()), seed=0)
    m = metrics(rec)
    assert rec.termination_reason == "time_limit"
    assert abs(m["min_distance_mean"] - 12.0) <= 1.0
    assert abs(m["consistency_mean"] / PAPER_CONSISTENCY[n] - 1.0) <= 0.03
    assert m["danger_time_s"] == 0.0
    # The tracker keeps the Fossen AUVs on the sim1 plan (paper: < 0.2 m).
    te = rec.extras["tracking_error_m"]
    assert np.sqrt(np.mean(te[int(5.0 / rec.dt_s):] ** 2)) < 0.2

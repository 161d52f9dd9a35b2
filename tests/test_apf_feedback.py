"""The APF computed afresh on the true state (a DAgger labeller that acts on the state it is shown)."""
import copy
import dataclasses

import numpy as np
import pytest

from fisher import make_env
from fisher.data.rollout import rollout
from fisher.eval.metrics import metrics
from fisher.experts.apf_feedback import APFFeedbackPolicy
from fisher.experts.dagger import Relabelled
from fisher.experts.pursuit import PursuitPolicy
from fisher.policies import make_policy
from fisher.table1 import D_MIN_M


def test_flying_itself_it_holds_the_apf_distance_without_danger():
    env = make_env("4", 4, sim="sim2", randomize=True)
    rec = rollout(env, make_policy("apf-feedback", "sim2"), seed=400001)  # it squeezes through the gap
    m = metrics(rec)
    assert rec.termination_reason == "time_limit", rec.termination_reason  # no collision, no lost target
    assert abs(m["min_distance_mean"] - D_MIN_M) < 1.0, m
    assert m["danger_time_s"] == 0.0, m


def _under_way(seed: int, steps: int):
    """A scenario-1, N = 2 episode flown ``steps`` steps by pure pursuit while an APFFeedbackPolicy labels
    every state (so that its memory is the episode's): (its world state, the labeller)."""
    env = make_env("1", 2, sim="sim2")
    env.reset(seed=seed)
    driver, labeller = PursuitPolicy(), APFFeedbackPolicy()
    driver.reset(env)
    labeller.reset(env)
    for _ in range(steps):
        w = env.world()
        labeller.act(None, w)
        a = driver.act(None, w)
        env.step({ag: a[i] for i, ag in enumerate(env.possible_agents)})
    return env.world(), labeller


def test_its_command_follows_the_state_it_is_shown():
    """An AUV put 6 m further behind the target is told to go faster, and one turned 60 degrees off its
    course is told to turn back: the command is feedback on the state, not a plan of its own."""
    w, labeller = _under_way(seed=3, steps=150)
    heading = np.arctan2(*w.target_vel[::-1])
    back = np.array([np.cos(heading), np.sin(heading)])

    def label(world):  # each query from the same memory (trail, squeeze, tracker)
        return copy.deepcopy(labeller).act(None, world)

    base = label(w)
    shifted = w.auv_state.copy()
    shifted[0, :2] -= 6.0 * back
    behind = label(dataclasses.replace(w, auv_state=shifted))
    assert behind[0, 0] > base[0, 0] + 0.1, (base, behind)

    turned = w.auv_state.copy()
    turned[0, 2] += np.pi / 3
    rot = np.array([[np.cos(np.pi / 3), -np.sin(np.pi / 3)], [np.sin(np.pi / 3), np.cos(np.pi / 3)]])
    vel = w.auv_vel_xy.copy()
    vel[0] = rot @ vel[0]
    left = label(dataclasses.replace(w, auv_state=turned, auv_vel_xy=vel))
    assert left[0, 1] < base[0, 1] - 0.1, (base, left)  # turned left of its course: it turns right


def test_auvs_that_swapped_places_are_given_each_others_slots():
    """Shown the AUVs swapped, it labels as if their names were swapped: no AUV is sent across the
    formation, through the other, to the slot it was given at reset."""
    w, labeller = _under_way(seed=4, steps=120)
    assert np.hypot(*(w.auv_state[0, :2] - w.auv_state[1, :2])) > 5.0  # two distinct places to swap
    keep = copy.deepcopy(labeller).act(None, w)
    swapped = copy.deepcopy(labeller)
    out = swapped.act(None, dataclasses.replace(w, auv_state=w.auv_state[::-1].copy(),
                                                auv_vel_xy=w.auv_vel_xy[::-1].copy()))
    assert swapped.reassignments == labeller.reassignments + 1
    np.testing.assert_allclose(out[::-1], keep, atol=0.05)
    held = copy.deepcopy(labeller)
    held.reassign_saving_m2 = 1e6  # never reassigned: AUV 0 is sent to its old slot, across the formation
    out = held.act(None, dataclasses.replace(w, auv_state=w.auv_state[::-1].copy(),
                                             auv_vel_xy=w.auv_vel_xy[::-1].copy()))
    assert held.episode_extras()["slot_reassignments"].tolist() == [labeller.reassignments]
    assert np.abs(out[::-1] - keep).max() > 0.2


def test_it_is_a_labeller_dagger_accepts():
    env = make_env("1", 2, sim="sim2")
    relabel = Relabelled(PursuitPolicy(), APFFeedbackPolicy())
    rec = rollout(env, relabel, seed=1)
    labels = relabel.episode_extras()["expert_action"]
    assert labels.shape == (rec.n_steps, 2, 2) and np.all(np.isfinite(labels))
    space = env.action_space(env.possible_agents[0])
    assert np.all(labels >= space.low) and np.all(labels <= space.high)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="rest_speed_mps"):
        APFFeedbackPolicy(rest_speed_mps=0.0)
    with pytest.raises(ValueError, match="reassign_saving_m2"):
        APFFeedbackPolicy(reassign_saving_m2=-1.0)
    with pytest.raises(TypeError, match="config"):
        APFFeedbackPolicy(config={"gain_per_s": 1.0})
    with pytest.raises(ValueError, match="sim2"):
        APFFeedbackPolicy().reset(make_env("1", 2, sim="sim1"))
    with pytest.raises(RuntimeError, match="before reset"):
        APFFeedbackPolicy().act(None, None)

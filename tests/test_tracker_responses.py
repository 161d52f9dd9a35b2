"""fisher.experts.tracker.perturbed_responses: the responses verify_tracker judges, for users to plot."""
import numpy as np
import pytest

from fisher.experts.tracker import ERROR_STATE_NAMES, WaypointTracker, perturbed_responses, verify_tracker


@pytest.fixture(scope="module")
def tracker():
    return WaypointTracker()


def test_responses_shapes_and_start(tracker):
    r = perturbed_responses(tracker, [1.2, 0.6], [0.0, 0.4], cross_track_m=0.1, heading_rad=0.02, horizon_steps=50)
    assert r.nonlinear.shape == r.linear.shape == (50, 4, len(ERROR_STATE_NAMES))
    np.testing.assert_array_equal(r.side, [1, 1, -1, -1])
    np.testing.assert_array_equal(r.speeds_mps, [1.2, 0.6, 1.2, 0.6])
    assert r.t_s[1] == pytest.approx(tracker.dt_s)
    # Both start from the measured perturbed error: 0.1 m across the path, on either side.
    np.testing.assert_array_equal(r.linear[0], r.nonlinear[0])
    np.testing.assert_allclose(r.nonlinear[0, :, 1], [0.1, 0.1, -0.1, -0.1], atol=1e-9)
    # The tracker brings the cross-track error back: it shrinks over the horizon.
    assert np.all(np.abs(r.nonlinear[-1, :, 1]) < 0.5 * np.abs(r.nonlinear[0, :, 1]))
    assert np.all(np.abs(np.linalg.eigvals(r.closed_loop)).max(axis=1) < 1)


def test_responses_are_what_verify_tracker_judges(tracker):
    V, W = np.array([0.9, 1.5]), np.array([0.2, -0.4])
    rep = verify_tracker(tracker, speeds_mps=V[:1], turn_rates_radps=W[:1])
    rel = perturbed_responses(tracker, V[:1], W[:1]).rel_error()
    assert rep.points[0].rel_error == pytest.approx(max(rel), rel=1e-12)


def test_deviation_shrinks_with_the_perturbation(tracker):
    # Nonlinearity, not model error: a tenth of the perturbation leaves a much smaller relative deviation.
    big = perturbed_responses(tracker, [1.2], [0.0], 0.1, 0.02).rel_error()
    small = perturbed_responses(tracker, [1.2], [0.0], 0.01, 0.002).rel_error()
    assert np.all(small < 0.3 * big)


def test_rejects_mismatched_points(tracker):
    with pytest.raises(ValueError, match="one length"):
        perturbed_responses(tracker, [1.0, 1.2], [0.0])

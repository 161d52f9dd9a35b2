"""The derived numbers of SPEC.md and the connectivity computation."""
import numpy as np
import pytest

from fisher.sim.connectivity import algebraic_connectivity, lambda2_of_laplacian, snr_laplacian
from fisher.sim.sonar import (communication_range, detection_radius, echo_margin_db,
                              pairwise_snr_db, thorp_alpha_db_per_km)


def test_thorp_alpha_at_10_khz():
    assert thorp_alpha_db_per_km(10.0) == pytest.approx(1.1870, abs=5e-5)


def test_detection_and_communication_ranges():
    assert detection_radius() == pytest.approx(25.03, abs=0.005)
    assert communication_range() == pytest.approx(421.7, abs=0.05)
    assert echo_margin_db(detection_radius()) == pytest.approx(0.0, abs=1e-8)


def test_pairwise_snr_values():
    assert pairwise_snr_db(14.02) == pytest.approx(50.05, abs=0.005)
    assert pairwise_snr_db(11.20) == pytest.approx(52.0, abs=0.01)


def test_obstacle_echo_margin_at_10_m():
    assert echo_margin_db(10.0) == pytest.approx(15.98, abs=0.005)


@pytest.mark.parametrize("n,expected", [(2, 100.1), (3, 150.2)])
def test_equal_spacing_gives_n_times_snr(n, expected):
    # Equal pairwise distance is possible in the plane only for N <= 3; N = 4
    # is covered by the square below.
    d = 14.02
    p = np.array([[0, 0], [d, 0]]) if n == 2 else np.array([[0, 0], [d, 0], [d / 2, d * np.sqrt(3) / 2]])
    a = pairwise_snr_db(d)
    assert algebraic_connectivity(p) == pytest.approx(n * a, rel=1e-12)
    assert algebraic_connectivity(p) == pytest.approx(expected, abs=0.1)


def test_square_of_four_consistency():
    # SPEC: for N = 4 the expert's 200.2 is, e.g., a square of side ~11.8 m.
    s = 11.8
    p = np.array([[0, 0], [s, 0], [s, s], [0, s]])
    assert algebraic_connectivity(p) == pytest.approx(200.2, abs=1.0)


def test_disconnected_swarm_has_zero_connectivity():
    p = np.array([[0, 0], [5, 0], [1000, 0], [1005, 0]])
    assert algebraic_connectivity(p) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("n", range(2, 9))
def test_closed_form_lambda2_equals_lapack(n):
    rng = np.random.default_rng(n)
    for _ in range(30):
        p = rng.uniform(0, 60, (n, 2))
        lap = snr_laplacian(p)
        assert lambda2_of_laplacian(lap) == pytest.approx(np.linalg.eigvalsh(lap)[1], rel=1e-9, abs=1e-9)


def test_connectivity_rejects_bad_input():
    with pytest.raises(ValueError, match="positions_xy"):
        algebraic_connectivity(np.zeros((1, 2)))
    with pytest.raises(ValueError, match="positions_xy"):
        algebraic_connectivity(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        algebraic_connectivity(np.array([[0, 0], [np.nan, 1]]))


def test_stacked_positions():
    p = np.stack([np.array([[0, 0], [14.02, 0]]), np.array([[0, 0], [11.2, 0]])])
    lam = algebraic_connectivity(p)
    assert lam.shape == (2,)
    assert lam[1] > lam[0]

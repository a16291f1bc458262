import numpy as np
import pytest

from carma.environment.sensor_fusion import kalman


def test_predict_moves_position_by_velocity_and_grows_covariance():
    x = np.array([0.0, 0.0, 10.0, -2.0])
    p = np.eye(4)
    x1, p1 = kalman.predict(x, p, 0.5, accel_psd=2.0)
    np.testing.assert_allclose(x1, [5.0, -1.0, 10.0, -2.0])
    # P' = F P F^T + Q: position variance 1 + 0.25 * 1 + q dt^3 / 3
    assert p1[0, 0] == pytest.approx(1.0 + 0.25 + 2.0 * 0.125 / 3.0)
    assert p1[2, 2] == pytest.approx(1.0 + 2.0 * 0.5)


def test_retrodiction_adds_process_noise_too():
    x = np.array([0.0, 0.0, 10.0, 0.0])
    x1, p1 = kalman.predict(x, np.eye(4), -0.5, accel_psd=2.0)
    assert x1[0] == pytest.approx(-5.0)
    assert p1[2, 2] == pytest.approx(2.0)


def test_update_is_inverse_variance_weighting_for_a_direct_measurement():
    x = np.array([0.0, 0.0, 0.0, 0.0])
    p = np.diag([4.0, 4.0, 1.0, 1.0])
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 1] = 1.0
    z = np.array([1.0, 2.0])
    r = np.diag([1.0, 4.0])
    x1, p1 = kalman.update(x, p, z, h, r)
    assert x1[0] == pytest.approx(4.0 / 5.0)
    assert x1[1] == pytest.approx(1.0)
    assert p1[0, 0] == pytest.approx(0.8)
    assert p1[1, 1] == pytest.approx(2.0)


def test_innovation_nis_is_the_squared_mahalanobis_distance():
    x = np.zeros(4)
    p = np.eye(4)
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 1] = 1.0
    innov = kalman.innovation(x, p, np.array([2.0, 0.0]), h, np.eye(2))
    assert innov.nis == pytest.approx(2.0)   # 2^2 / (1 + 1)
    assert innov.log_det_s == pytest.approx(np.log(4.0))


def test_process_noise_across_the_heading_can_differ_from_along_it():
    import math
    q = kalman.process_noise(1.0, 3.0, cross_psd=12.0, yaw_rad=math.pi / 2.0)   # heading north
    assert q[0, 0] == pytest.approx(12.0 / 3.0) and q[1, 1] == pytest.approx(3.0 / 3.0)   # east is across
    assert q[2, 2] == pytest.approx(12.0) and q[3, 3] == pytest.approx(3.0)
    assert np.allclose(kalman.process_noise(0.5, 2.0), kalman.process_noise(0.5, 2.0, 2.0, 0.7))


def _spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + 0.05 * np.eye(n)


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_mahalanobis_matches_a_linear_solve_and_the_log_determinant(dim):
    rng = np.random.default_rng(dim)
    for _ in range(200):
        s = _spd(rng, dim) * rng.uniform(0.01, 100.0)
        y = rng.normal(size=dim) * 10.0
        nis, log_det = kalman.mahalanobis(s.tolist(), y.tolist())
        assert nis == pytest.approx(float(y @ np.linalg.solve(s, y)), rel=1e-9)
        assert log_det == pytest.approx(float(np.linalg.slogdet(s)[1]), rel=1e-9, abs=1e-9)


def test_mahalanobis_rejects_a_covariance_that_is_not_positive_definite():
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        kalman.mahalanobis([[1.0, 2.0], [2.0, 1.0]], [1.0, 0.0])
    with pytest.raises(np.linalg.LinAlgError):
        kalman.innovation(np.zeros(4), np.zeros((4, 4)), np.zeros(2),
                          np.eye(4)[:2], np.zeros((2, 2)))


def test_process_noise_equals_the_outer_product_form_exactly():
    """The scalar construction evaluates every entry as the outer-product form does."""
    import math
    rng = np.random.default_rng(11)
    for _ in range(500):
        dt = float(rng.uniform(-1.0, 1.0))
        yaw = float(rng.uniform(-4.0, 4.0))
        accel, cross = float(rng.uniform(0.1, 5.0)), float(rng.uniform(0.1, 20.0))
        along = np.array([math.cos(yaw), math.sin(yaw)])
        across = np.array([-along[1], along[0]])
        d = abs(dt)
        for axis, args in ((accel * np.outer(along, along) + cross * np.outer(across, across),
                            (cross, yaw)), (accel * np.eye(2), (None, 0.0))):
            ref = np.zeros((4, 4))
            ref[:2, :2] = axis * d ** 3 / 3.0
            ref[:2, 2:] = ref[2:, :2] = axis * d ** 2 / 2.0
            ref[2:, 2:] = axis * d
            np.testing.assert_array_equal(kalman.process_noise(dt, accel, *args), ref)


def test_predict_keeps_the_covariance_symmetric():
    rng = np.random.default_rng(3)
    p = _spd(rng, 4)
    _, p1 = kalman.predict(np.zeros(4), p, 0.37, 3.0, 12.0, 0.4)
    np.testing.assert_array_equal(p1, p1.T)


def _random_spd(rng, n, scale=1.0):
    a = rng.normal(size=(n, n))
    return a @ a.T * scale + 0.01 * np.eye(n)


@pytest.mark.parametrize("dof", [2, 4])
def test_direct_innovation_and_update_give_the_same_floats_as_the_matrix_forms(dof):
    # The BSM path skips the products with H = [I 0]; they are exact, so nothing changes.
    rng = np.random.default_rng(dof)
    h = np.eye(4)[:dof]
    for _ in range(300):
        x = rng.normal(size=4) * 50.0
        p = _random_spd(rng, 4, float(rng.uniform(0.01, 10.0)))
        z = x[:dof] + rng.normal(size=dof)
        r = _random_spd(rng, dof, 0.5)
        r = 0.5 * (r + r.T)
        ref = kalman.innovation(x, p, z, h, r)
        got = kalman.direct_innovation(x, p, z, r)
        assert got.residual.tolist() == ref.residual.tolist()
        assert got.covariance.tolist() == ref.covariance.tolist()
        assert (got.nis, got.log_det_s) == (ref.nis, ref.log_det_s)
        x_ref, p_ref = kalman.update(x, p, z, h, r, ref)
        x_got, p_got = kalman.direct_update(x, p, r, got)
        assert x_got.tolist() == x_ref.tolist()
        assert p_got.tolist() == p_ref.tolist()


def test_solve_matches_numpy_and_still_raises_on_a_singular_matrix():
    rng = np.random.default_rng(3)
    for n in (2, 3, 4):
        a = _random_spd(rng, n)
        b = rng.normal(size=(n, 5))
        assert kalman.solve(a, b).tolist() == np.linalg.solve(a, b).tolist()
        assert kalman.solve(a, b[:, 0]).tolist() == np.linalg.solve(a, b[:, 0]).tolist()
    with pytest.raises(np.linalg.LinAlgError), np.errstate(all="ignore"):
        kalman.solve(np.zeros((2, 2)), np.ones(2))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_written_out_mahalanobis_matches_the_general_loop_bit_for_bit(n):
    rng = np.random.default_rng(10 + n)
    for _ in range(500):
        s = _random_spd(rng, n, float(rng.uniform(1e-3, 1e3)))
        s = 0.5 * (s + s.T)
        y = (rng.normal(size=n) * rng.uniform(0.01, 100.0)).tolist()
        assert kalman.mahalanobis(s.tolist(), y) == kalman._mahalanobis_loop(s.tolist(), y)
        nis, log_det = kalman.mahalanobis(s.tolist(), y)
        assert nis == pytest.approx(float(np.array(y) @ np.linalg.solve(s, np.array(y))), rel=1e-6)
        assert log_det == pytest.approx(float(np.linalg.slogdet(s)[1]), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_written_out_mahalanobis_rejects_a_matrix_that_is_not_positive_definite(n):
    s = np.eye(n)
    s[n - 1, n - 1] = -1.0
    with pytest.raises(np.linalg.LinAlgError):
        kalman.mahalanobis(s.tolist(), [1.0] * n)

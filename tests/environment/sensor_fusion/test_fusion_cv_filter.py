"""The scalar track filter (cv_filter) against the numpy matrix forms (kalman) on random cases."""

import math

import numpy as np
import pytest

from carma.environment.sensor_fusion import cv_filter as cv
from carma.environment.sensor_fusion import kalman

RTOL = 1e-9


def _spd(rng, n, scale=1.0):
    a = rng.normal(size=(n, n))
    s = a @ a.T * scale + 0.05 * scale * np.eye(n)
    return 0.5 * (s + s.T)


def _close(got, ref, scale):
    """Relative to the matrix' own size: a difference of rounding, not of algebra."""
    np.testing.assert_allclose(np.asarray(got, dtype=float), ref, rtol=RTOL, atol=RTOL * scale)


def test_pack_and_unpack_round_trip_and_index_the_upper_triangle():
    rng = np.random.default_rng(1)
    p = _spd(rng, 4)
    c = cv.pack(p)
    assert len(c) == 10
    np.testing.assert_array_equal(cv.unpack(c), p)
    for (i, j), k in cv.PACKED_INDEX.items():
        assert c[k] == p[i, j]


@pytest.mark.parametrize("lateral", [False, True])
def test_predict_matches_the_matrix_form(lateral):
    rng = np.random.default_rng(2 + lateral)
    for _ in range(500):
        x = rng.normal(size=4) * 30.0
        p = _spd(rng, 4, float(rng.uniform(0.01, 20.0)))
        dt = float(rng.uniform(-1.0, 2.0))
        accel = float(rng.uniform(0.1, 5.0))
        args = (float(rng.uniform(0.1, 20.0)), float(rng.uniform(-4.0, 4.0))) if lateral else ()
        x_ref, p_ref = kalman.predict(x, p, dt, accel, *args)
        x_got, c_got = cv.predict(tuple(x.tolist()), cv.pack(p), dt, accel, *args)
        _close(x_got, x_ref, float(np.abs(x_ref).max()))
        _close(cv.unpack(c_got), p_ref, float(np.abs(p_ref).max()))
        assert cv.position_of(tuple(x.tolist()), dt) == x_got[:2]


@pytest.mark.parametrize("dof", [2, 4])
def test_direct_innovation_and_update_match_the_matrix_forms(dof):
    rng = np.random.default_rng(10 + dof)
    h = np.eye(4)[:dof]
    for _ in range(500):
        x = rng.normal(size=4) * 50.0
        p = _spd(rng, 4, float(rng.uniform(0.01, 10.0)))
        r = _spd(rng, dof, float(rng.uniform(0.05, 5.0)))
        z = x[:dof] + rng.normal(size=dof) * 2.0
        ref = kalman.innovation(x, p, z, h, r)
        xt, c = tuple(x.tolist()), cv.pack(p)
        got = cv.direct_innovation(xt, c, tuple(z.tolist()), r.tolist())
        _close(got.residual, ref.residual, 1.0)
        assert got.nis == pytest.approx(ref.nis, rel=RTOL)
        assert got.log_det_s == pytest.approx(ref.log_det_s, rel=RTOL, abs=RTOL)
        x_ref, p_ref = kalman.update(x, p, z, h, r, ref)
        x_got, c_got = cv.update(xt, c, got)
        _close(x_got, x_ref, float(np.abs(x_ref).max()))
        _close(cv.unpack(c_got), p_ref, float(np.abs(p).max()))


def test_radar_innovation_and_update_match_the_matrix_forms():
    rng = np.random.default_rng(7)
    for _ in range(500):
        x = rng.normal(size=4) * 30.0
        p = _spd(rng, 4, float(rng.uniform(0.01, 10.0)))
        bearing = float(rng.uniform(-math.pi, math.pi))
        u0, u1 = math.cos(bearing), math.sin(bearing)
        h = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, u0, u1]])
        r = _spd(rng, 3, float(rng.uniform(0.01, 3.0)))
        r[0, 2] = r[2, 0] = r[1, 2] = r[2, 1] = 0.0     # the radar's R: position block and range rate
        z = h @ x + rng.normal(size=3)
        ref = kalman.innovation(x, p, z, h, r)
        xt, c = tuple(x.tolist()), cv.pack(p)
        got = cv.radar_innovation(xt, c, tuple(z.tolist()), u0, u1, r.tolist())
        assert got.nis == pytest.approx(ref.nis, rel=RTOL)
        assert got.log_det_s == pytest.approx(ref.log_det_s, rel=RTOL, abs=RTOL)
        x_ref, p_ref = kalman.update(x, p, z, h, r, ref)
        x_got, c_got = cv.update(xt, c, got)
        _close(x_got, x_ref, float(np.abs(x_ref).max()))
        _close(cv.unpack(c_got), p_ref, float(np.abs(p).max()))


def test_an_innovation_covariance_that_is_not_positive_definite_raises():
    c = cv.pack(np.eye(4))
    with pytest.raises(np.linalg.LinAlgError):
        cv.direct_innovation((0.0,) * 4, c, (1.0, 0.0), [[-2.0, 0.0], [0.0, 1.0]])
    with pytest.raises(np.linalg.LinAlgError):
        cv.radar_innovation((0.0,) * 4, c, (1.0, 0.0, 0.0), 1.0, 0.0,
                            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -3.0]])
    with pytest.raises(ValueError, match="2 or 4"):
        cv.direct_innovation((0.0,) * 4, c, (1.0, 0.0, 0.0), np.eye(3).tolist())


def test_the_update_keeps_the_covariance_positive_definite_over_many_cycles():
    """A long predict/update run (BSM-like noise): the packed covariance stays a valid one."""
    rng = np.random.default_rng(5)
    x, c = (0.0, 0.0, 25.0, 0.0), cv.pack(np.diag([4.0, 4.0, 100.0, 100.0]))
    r = np.diag([2.25, 2.25, 0.09, 0.2]).tolist()
    for k in range(2000):
        x, c = cv.predict(x, c, 0.1, 3.0, 3.0, 0.0)
        truth = np.array([25.0 * 0.1 * (k + 1), 0.0, 25.0, 0.0])
        z = tuple((truth + rng.normal(size=4) * np.sqrt(np.diag(r))).tolist())
        x, c = cv.update(x, c, cv.direct_innovation(x, c, z, r))
    assert np.all(np.linalg.eigvalsh(cv.unpack(c)) > 0.0)
    assert abs(x[0] - 25.0 * 0.1 * 2000) < 5.0

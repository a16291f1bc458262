"""Linear Kalman filter pieces for a 2-D constant-velocity model.

State ``[x, y, vx, vy]`` (m, m, m/s, m/s).  The process noise is the continuous
white-acceleration model: acceleration is white noise with power spectral density
``accel_psd`` (m^2/s^3) on each axis, or, with ``cross_psd`` and ``yaw_rad``, ``accel_psd``
along the direction ``yaw_rad`` and ``cross_psd`` across it (a road vehicle's lateral
manoeuvres -- a lane change -- are quicker than its along-track speed changes would let a
single isotropic value follow).  Functions are pure: they return new arrays.

These are the matrix forms: the tracker's per-track predictions and updates use the
same algebra written out on floats (:mod:`.cv_filter`, tested against these), and these
for what is rare or batched (merging two tracks, the host filter's position update).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "STATE_DIM",
    "Innovation",
    "transition_matrix",
    "process_noise",
    "predict",
    "mahalanobis",
    "innovation",
    "update",
    "solve",
    "direct_innovation",
    "direct_update",
]

STATE_DIM = 4


@dataclass(frozen=True, slots=True)
class Innovation:
    """A measurement's residual against a prediction.

    ``nis`` is the squared Mahalanobis distance ``y^T S^-1 y`` (chi-square with
    ``len(y)`` degrees of freedom when the filter is consistent) and ``log_det_s`` the
    log-determinant of ``S``; ``nis + log_det_s`` is the negative log-likelihood up to a
    constant, the cost the assignment minimises.
    """

    residual: np.ndarray
    covariance: np.ndarray
    nis: float
    log_det_s: float


_EYE4 = np.eye(STATE_DIM)
_EYE4.setflags(write=False)

try:   # the LAPACK gesv kernel behind np.linalg.solve, without its ~10 us of argument checks
    from numpy.linalg import _umath_linalg as _lapack

    _GESV, _GESV1 = _lapack.solve, _lapack.solve1
except (ImportError, AttributeError):      # another numpy layout: the public function
    _GESV = _GESV1 = None


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for a square float64 ``a`` and a float64 matrix or vector
    ``b`` -- the same kernel, so the same floats.  A non-finite result (a singular ``a``; the callers' ``a`` passed a Cholesky
    test, so this does not happen in practice) is redone by ``np.linalg.solve`` so that it
    raises :class:`numpy.linalg.LinAlgError` as before."""
    kernel = _GESV1 if b.ndim == 1 else _GESV
    if kernel is not None:
        try:
            x = kernel(a, b, signature="dd->d")
        except RuntimeWarning:          # warnings raised as errors: a singular ``a``
            x = None
        if x is not None and math.isfinite(float(x.sum())):
            return x
    return np.linalg.solve(a, b)


def transition_matrix(dt_s: float) -> np.ndarray:
    """State transition over ``dt_s`` seconds (negative values retrodict)."""
    f = _EYE4.copy()
    f[0, 2] = dt_s
    f[1, 3] = dt_s
    return f


def process_noise(dt_s: float, accel_psd: float, cross_psd: float | None = None,
                  yaw_rad: float = 0.0) -> np.ndarray:
    """Discretised white-acceleration noise over ``|dt_s|`` seconds: ``accel_psd`` on both
    axes, or ``accel_psd`` along ``yaw_rad`` and ``cross_psd`` across it.

    Built from scalars (this runs once per track and prediction): the per-axis block is
    ``accel_psd u u^T + cross_psd n n^T`` (``u`` along the heading, ``n`` across it), each
    entry evaluated in the same order as the outer-product form, so the result does not
    depend on which form computed it.
    """
    dt = abs(dt_s)
    if cross_psd is None:
        a00 = a11 = accel_psd * 1.0
        a01 = accel_psd * 0.0
    else:
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        a00 = accel_psd * (c * c) + cross_psd * (s * s)
        a01 = accel_psd * (c * s) + cross_psd * (-s * c)
        a11 = accel_psd * (s * s) + cross_psd * (c * c)
    dt3, dt2 = dt ** 3, dt ** 2
    p00, p01, p11 = a00 * dt3 / 3.0, a01 * dt3 / 3.0, a11 * dt3 / 3.0
    c00, c01, c11 = a00 * dt2 / 2.0, a01 * dt2 / 2.0, a11 * dt2 / 2.0
    v00, v01, v11 = a00 * dt, a01 * dt, a11 * dt
    return np.array([[p00, p01, c00, c01],
                     [p01, p11, c01, c11],
                     [c00, c01, v00, v01],
                     [c01, c11, v01, v11]])


def predict(x: np.ndarray, p: np.ndarray, dt_s: float, accel_psd: float,
            cross_psd: float | None = None, yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Propagate state and covariance by ``dt_s`` seconds (see :func:`process_noise`)."""
    f = transition_matrix(dt_s)
    p_new = f @ p @ f.T
    p_new += process_noise(dt_s, accel_psd, cross_psd, yaw_rad)   # in place: one array less
    return f @ x, 0.5 * (p_new + p_new.T)


def mahalanobis(s: list[list[float]], y: list[float]) -> tuple[float, float]:
    """``(y^T S^-1 y, log det S)`` of a small symmetric positive definite ``S`` (rows as
    lists), by a Cholesky factorisation in scalars: for the 2x2 to 4x4 innovations of this
    module that is several times cheaper than a LAPACK solve plus a log-determinant, and a
    non-positive pivot is exactly the test that ``S`` is positive definite.

    Raises :class:`numpy.linalg.LinAlgError` when it is not.

    The 2-, 3- and 4-dimensional cases (every radar and BSM innovation) are written out:
    the same operations in the same order as the general loop, so the same floats, at
    about a third of the cost.
    """
    n = len(y)
    if n == 3:
        return _mahalanobis3(s, y)
    if n == 4:
        return _mahalanobis4(s, y)
    if n == 2:
        return _mahalanobis2(s, y)
    return _mahalanobis_loop(s, y)


def _not_positive_definite() -> np.linalg.LinAlgError:
    return np.linalg.LinAlgError("innovation covariance is not positive definite")


def _mahalanobis2(s: list[list[float]], y: list[float]) -> tuple[float, float]:
    d0 = s[0][0]
    if not d0 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(d0)
    w0 = y[0] / l00
    l10 = s[1][0] / l00
    d1 = s[1][1] - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    w1 = (y[1] - l10 * w0) / math.sqrt(d1)
    return w0 * w0 + w1 * w1, math.log(d0) + math.log(d1)


def _mahalanobis3(s: list[list[float]], y: list[float]) -> tuple[float, float]:
    d0 = s[0][0]
    if not d0 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(d0)
    w0 = y[0] / l00
    s1, s2 = s[1], s[2]
    l10 = s1[0] / l00
    d1 = s1[1] - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    l11 = math.sqrt(d1)
    w1 = (y[1] - l10 * w0) / l11
    l20 = s2[0] / l00
    l21 = (s2[1] - l20 * l10) / l11
    d2 = s2[2] - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise _not_positive_definite()
    w2 = (y[2] - l20 * w0 - l21 * w1) / math.sqrt(d2)
    return (w0 * w0 + w1 * w1 + w2 * w2,
            math.log(d0) + math.log(d1) + math.log(d2))


def _mahalanobis4(s: list[list[float]], y: list[float]) -> tuple[float, float]:
    d0 = s[0][0]
    if not d0 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(d0)
    w0 = y[0] / l00
    s1, s2, s3 = s[1], s[2], s[3]
    l10 = s1[0] / l00
    d1 = s1[1] - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    l11 = math.sqrt(d1)
    w1 = (y[1] - l10 * w0) / l11
    l20 = s2[0] / l00
    l21 = (s2[1] - l20 * l10) / l11
    d2 = s2[2] - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise _not_positive_definite()
    l22 = math.sqrt(d2)
    w2 = (y[2] - l20 * w0 - l21 * w1) / l22
    l30 = s3[0] / l00
    l31 = (s3[1] - l30 * l10) / l11
    l32 = (s3[2] - l30 * l20 - l31 * l21) / l22
    d3 = s3[3] - l30 * l30 - l31 * l31 - l32 * l32
    if not d3 > 0.0:
        raise _not_positive_definite()
    w3 = (y[3] - l30 * w0 - l31 * w1 - l32 * w2) / math.sqrt(d3)
    return (w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3,
            math.log(d0) + math.log(d1) + math.log(d2) + math.log(d3))


def _mahalanobis_loop(s: list[list[float]], y: list[float]) -> tuple[float, float]:
    """:func:`mahalanobis` for any size (the general Cholesky loop)."""
    n = len(y)
    low: list[list[float]] = []
    w: list[float] = []          # L^-1 y, built row by row
    nis = 0.0
    log_det = 0.0
    for i in range(n):
        row = s[i]
        li: list[float] = []
        for j in range(i):
            lj = low[j]
            acc = row[j]
            for k in range(j):
                acc -= li[k] * lj[k]
            li.append(acc / lj[j])
        d = row[i]
        for k in range(i):
            d -= li[k] * li[k]
        if not d > 0.0:
            raise np.linalg.LinAlgError("innovation covariance is not positive definite")
        lii = math.sqrt(d)
        li.append(lii)
        low.append(li)
        acc = y[i]
        for k in range(i):
            acc -= li[k] * w[k]
        wi = acc / lii
        w.append(wi)
        nis += wi * wi
        log_det += math.log(d)
    return nis, log_det


def innovation(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray
               ) -> Innovation:
    """Residual of measurement ``z = h x + noise(r)`` against the state ``(x, p)``.

    Raises :class:`numpy.linalg.LinAlgError` when the innovation covariance is not
    positive definite.
    """
    y = z - h @ x
    s = h @ p @ h.T + r
    s = 0.5 * (s + s.T)
    nis, log_det = mahalanobis(s.tolist(), y.tolist())
    return Innovation(residual=y, covariance=s, nis=nis, log_det_s=log_det)


def update(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray,
           innov: Innovation | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Kalman measurement update (Joseph form, so ``p`` stays symmetric positive definite)."""
    if innov is None:
        innov = innovation(x, p, z, h, r)
    gain = solve(innov.covariance, h @ p).T  # P H^T S^-1 (S symmetric)
    x_new = x + gain @ innov.residual
    i_kh = (_EYE4 if len(x) == STATE_DIM else np.eye(len(x))) - gain @ h
    p_new = i_kh @ p @ i_kh.T + gain @ r @ gain.T
    return x_new, 0.5 * (p_new + p_new.T)


def direct_innovation(x: np.ndarray, p: np.ndarray, z: np.ndarray, r: np.ndarray) -> Innovation:
    """:func:`innovation` of a measurement of the first ``len(z)`` state components
    (``H = [I 0]``: a BSM's position, or position and velocity), in scalars.

    Entry by entry the same floats as the matrix form: the products with ``H``'s ones and
    zeros are exact, so ``y_i = z_i - x_i`` and ``S_ij = ((P_ij + R_ij) + (P_ji + R_ji)) / 2``.
    """
    n = len(z)
    xl, zl = x.tolist(), z.tolist()
    pl, rl = p.tolist(), r.tolist()
    y = [zl[i] - xl[i] for i in range(n)]
    s = [[0.5 * ((pl[i][j] + rl[i][j]) + (pl[j][i] + rl[j][i])) for j in range(n)]
         for i in range(n)]
    nis, log_det = mahalanobis(s, y)
    return Innovation(residual=np.array(y), covariance=np.array(s), nis=nis, log_det_s=log_det)


def direct_update(x: np.ndarray, p: np.ndarray, r: np.ndarray, innov: Innovation
                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`update` for ``H = [I 0]`` with the innovation of :func:`direct_innovation`:
    the same operations without the products by ``H`` (exact, so the result is the same)."""
    n = len(innov.residual)
    gain = solve(innov.covariance, p[:n]).T
    x_new = x + gain @ innov.residual
    if n == len(x):
        i_kh = _EYE4 - gain if n == STATE_DIM else np.eye(n) - gain
    else:
        kh = np.zeros((len(x), len(x)))
        kh[:, :n] = gain
        i_kh = (_EYE4 if len(x) == STATE_DIM else np.eye(len(x))) - kh
    p_new = i_kh @ p @ i_kh.T + gain @ r @ gain.T
    return x_new, 0.5 * (p_new + p_new.T)

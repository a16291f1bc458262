"""The 4-state constant-velocity track filter in plain Python floats.

Every track of :mod:`.tracker` is predicted and updated one at a time, many thousand
times a second with twenty vehicles hearing each other: at that size (4 states, 2 to 4
measured values) numpy's per-call overhead is most of the cost, so the algebra is
written out here on floats.  The matrix forms of :mod:`.kalman` remain the reference
(the tests compare both on random cases to 1e-9 relative).

Representation:

* a state ``x`` is a tuple ``(x_m, y_m, vx_mps, vy_mps)``;
* a covariance ``c`` is the upper triangle of the symmetric 4x4 matrix, row by row:
  ``(P00, P01, P02, P03, P11, P12, P13, P22, P23, P33)`` (:data:`PACKED_INDEX` maps
  ``(i, j)`` to its position), so it is symmetric by construction;
* a measurement covariance ``r`` is given as rows (a list or tuple of ``n`` rows of
  ``n`` floats), of which only the upper triangle is read.

The update is the Kalman update through the Cholesky factor ``L`` of the innovation
covariance ``S = H P H^T + R``: with ``W = P H^T L^-T`` and ``w = L^-1 y``, the gain is
``K = W L^-1``, the new state ``x + W w`` and the new covariance ``P - W W^T``.  That is
algebraically the Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` of :func:`.kalman.update`
(the two are equal for the optimal gain); it is evaluated on the ten unique entries, so
it stays exactly symmetric, and the factor is the one the gate test already computed
(``nis = w . w``), so an update costs one triangular solve per state row.  It differs
from the matrix form only by rounding (about 1e-15 relative); the measurement noise of
both sensors (radar at least 1 cm, a BSM about a metre) keeps ``R`` far from the
precision where the two forms' rounding would matter.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "PACKED_INDEX",
    "Innovation",
    "pack",
    "unpack",
    "rows",
    "predict",
    "position_of",
    "direct_innovation",
    "radar_innovation",
    "update",
]

State = tuple[float, float, float, float]
Packed = tuple[float, float, float, float, float, float, float, float, float, float]

PACKED_INDEX: dict[tuple[int, int], int] = {}
for _i in range(4):
    for _j in range(4):
        _a, _b = min(_i, _j), max(_i, _j)
        PACKED_INDEX[(_i, _j)] = (0, 4, 7, 9)[_a] + (_b - _a)
del _i, _j, _a, _b


def pack(p: np.ndarray | list[list[float]]) -> Packed:
    """The packed upper triangle of a 4x4 covariance (the mean of ``P_ij`` and ``P_ji``)."""
    m = p.tolist() if isinstance(p, np.ndarray) else p
    (p00, p01, p02, p03), (p10, p11, p12, p13), (p20, p21, p22, p23), (p30, p31, p32, p33) = m
    return (float(p00), 0.5 * (p01 + p10), 0.5 * (p02 + p20), 0.5 * (p03 + p30),
            float(p11), 0.5 * (p12 + p21), 0.5 * (p13 + p31),
            float(p22), 0.5 * (p23 + p32), float(p33))


def rows(c: Packed) -> list[list[float]]:
    """The full 4x4 matrix of a packed covariance, as rows."""
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = c
    return [[p00, p01, p02, p03], [p01, p11, p12, p13], [p02, p12, p22, p23], [p03, p13, p23, p33]]


def unpack(c: Packed) -> np.ndarray:
    """The full 4x4 matrix of a packed covariance."""
    return np.array(rows(c))


def position_of(x: State, dt_s: float) -> tuple[float, float]:
    """The position of :func:`predict` without the covariance (``x + dt v``)."""
    return x[0] + dt_s * x[2], x[1] + dt_s * x[3]


def predict(x: State, c: Packed, dt_s: float, accel_psd: float, cross_psd: float | None = None,
            yaw_rad: float = 0.0, accel_mps2: float = 0.0, accel_for_s: float | None = None
            ) -> tuple[State, Packed]:
    """``F x + B u`` and ``F P F^T + Q`` over ``dt_s`` seconds (negative retrodicts); ``Q`` is
    :func:`.kalman.process_noise`: white acceleration of spectral density ``accel_psd`` on
    both axes, or ``accel_psd`` along ``yaw_rad`` and ``cross_psd`` across it.

    ``accel_mps2`` is a known acceleration along ``yaw_rad`` (a BSM's longitudinal
    acceleration), acting during the first ``accel_for_s`` seconds of the interval (all
    of it when None; clamped to ``0 .. |dt_s|``): it moves the velocity by ``a d`` and the
    position by ``a d (|dt| - d / 2)`` (the velocity change takes the sign of ``dt_s``),
    the covariance not at all.  The input never reverses the velocity along ``yaw_rad``:
    it stops acting when that speed reaches zero (a vehicle braking to a stop stays there).
    Without it a braking vehicle's predicted speed stays at its last measured value.
    """
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = c
    d = dt_s
    dd = d * d
    if cross_psd is None:
        a00 = a11 = accel_psd
        a01 = 0.0
    else:
        cs, sn = math.cos(yaw_rad), math.sin(yaw_rad)
        a00 = accel_psd * (cs * cs) + cross_psd * (sn * sn)
        a01 = (accel_psd - cross_psd) * (cs * sn)
        a11 = accel_psd * (sn * sn) + cross_psd * (cs * cs)
    ad = abs(d)
    q3 = ad * ad * ad / 3.0
    q2 = 0.5 * ad * ad
    x0, x1, v0, v1 = x
    if accel_mps2 != 0.0 and d != 0.0:
        on = ad if accel_for_s is None else min(max(accel_for_s, 0.0), ad)
        cs, sn = math.cos(yaw_rad), math.sin(yaw_rad)
        rate = accel_mps2 if d > 0.0 else -accel_mps2     # along-yaw speed change per second
        along = v0 * cs + v1 * sn
        if rate < 0.0 and along > 0.0:
            on = min(on, along / -rate)       # a vehicle braking to a stop stays stopped
        dv = rate * on
        # the input's displacement, the same both ways: x(t + d) = x + v d + a d^2 / 2
        dx = accel_mps2 * on * (ad - 0.5 * on)
        x0, x1, v0n, v1n = x0 + dx * cs, x1 + dx * sn, v0 + dv * cs, v1 + dv * sn
        state = (x0 + d * v0, x1 + d * v1, v0n, v1n)
    else:
        state = (x0 + d * v0, x1 + d * v1, v0, v1)
    return state, (
        p00 + 2.0 * d * p02 + dd * p22 + a00 * q3,
        p01 + d * (p03 + p12) + dd * p23 + a01 * q3,
        p02 + d * p22 + a00 * q2,
        p03 + d * p23 + a01 * q2,
        p11 + 2.0 * d * p13 + dd * p33 + a11 * q3,
        p12 + d * p23 + a01 * q2,
        p13 + d * p33 + a11 * q2,
        p22 + a00 * ad,
        p23 + a01 * ad,
        p33 + a11 * ad,
    )


class Innovation:
    """A measurement's residual against a prediction, with what the update needs.

    ``nis`` is ``y^T S^-1 y`` and ``log_det_s`` the log-determinant of ``S`` (as in
    :class:`.kalman.Innovation`); ``low`` is the Cholesky factor of ``S`` (its lower
    triangle row by row: ``l00, l10, l11, l20, ...``), ``w = L^-1 y`` and ``pht`` the four
    rows of ``P H^T``.
    """

    __slots__ = ("residual", "nis", "log_det_s", "low", "w", "pht")

    def __init__(self, residual: tuple[float, ...], nis: float, log_det_s: float,
                 low: tuple[float, ...], w: tuple[float, ...], pht: tuple[tuple[float, ...], ...]
                 ) -> None:
        self.residual = residual
        self.nis = nis
        self.log_det_s = log_det_s
        self.low = low
        self.w = w
        self.pht = pht


def _not_positive_definite() -> np.linalg.LinAlgError:
    return np.linalg.LinAlgError("innovation covariance is not positive definite")


def _factor2(s00: float, s01: float, s11: float, y0: float, y1: float,
             pht: tuple[tuple[float, ...], ...]) -> Innovation:
    """Cholesky factor of the 2x2 ``S`` (upper entries), ``w = L^-1 y``."""
    if not s00 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(s00)
    l10 = s01 / l00
    d1 = s11 - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    l11 = math.sqrt(d1)
    w0 = y0 / l00
    w1 = (y1 - l10 * w0) / l11
    return Innovation((y0, y1), w0 * w0 + w1 * w1, math.log(s00) + math.log(d1),
                      (l00, l10, l11), (w0, w1), pht)


def _factor3(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float,
             y0: float, y1: float, y2: float, pht: tuple[tuple[float, ...], ...]) -> Innovation:
    """Cholesky factor of the 3x3 ``S`` (upper entries), ``w = L^-1 y``."""
    if not s00 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(s00)
    l10, l20 = s01 / l00, s02 / l00
    d1 = s11 - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    l11 = math.sqrt(d1)
    l21 = (s12 - l20 * l10) / l11
    d2 = s22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise _not_positive_definite()
    l22 = math.sqrt(d2)
    w0 = y0 / l00
    w1 = (y1 - l10 * w0) / l11
    w2 = (y2 - l20 * w0 - l21 * w1) / l22
    return Innovation((y0, y1, y2), w0 * w0 + w1 * w1 + w2 * w2,
                      math.log(s00) + math.log(d1) + math.log(d2),
                      (l00, l10, l11, l20, l21, l22), (w0, w1, w2), pht)


def _factor4(s00: float, s01: float, s02: float, s03: float, s11: float, s12: float, s13: float,
             s22: float, s23: float, s33: float, y: tuple[float, float, float, float],
             pht: tuple[tuple[float, ...], ...]) -> Innovation:
    """Cholesky factor of the 4x4 ``S`` (upper entries), ``w = L^-1 y``."""
    if not s00 > 0.0:
        raise _not_positive_definite()
    l00 = math.sqrt(s00)
    l10, l20, l30 = s01 / l00, s02 / l00, s03 / l00
    d1 = s11 - l10 * l10
    if not d1 > 0.0:
        raise _not_positive_definite()
    l11 = math.sqrt(d1)
    l21 = (s12 - l20 * l10) / l11
    l31 = (s13 - l30 * l10) / l11
    d2 = s22 - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        raise _not_positive_definite()
    l22 = math.sqrt(d2)
    l32 = (s23 - l30 * l20 - l31 * l21) / l22
    d3 = s33 - l30 * l30 - l31 * l31 - l32 * l32
    if not d3 > 0.0:
        raise _not_positive_definite()
    l33 = math.sqrt(d3)
    y0, y1, y2, y3 = y
    w0 = y0 / l00
    w1 = (y1 - l10 * w0) / l11
    w2 = (y2 - l20 * w0 - l21 * w1) / l22
    w3 = (y3 - l30 * w0 - l31 * w1 - l32 * w2) / l33
    return Innovation(y, w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3,
                      math.log(s00) + math.log(d1) + math.log(d2) + math.log(d3),
                      (l00, l10, l11, l20, l21, l22, l30, l31, l32, l33), (w0, w1, w2, w3), pht)


def direct_innovation(x: State, c: Packed, z: tuple[float, ...] | list[float],
                      r: tuple[tuple[float, ...], ...] | list[list[float]]) -> Innovation:
    """The innovation of a measurement ``z`` of the first ``len(z)`` state components
    (``H = [I 0]``: a BSM's position, or position and velocity; 2 or 4 values) with
    covariance ``r`` (rows; the upper triangle is read).

    Raises :class:`numpy.linalg.LinAlgError` when ``S`` is not positive definite.
    """
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = c
    if len(z) == 2:
        (r00, r01), (_, r11) = r
        return _factor2(p00 + r00, p01 + r01, p11 + r11, z[0] - x[0], z[1] - x[1],
                        ((p00, p01), (p01, p11), (p02, p12), (p03, p13)))
    if len(z) != 4:
        raise ValueError(f"direct_innovation: need 2 or 4 measured values, got {len(z)}")
    (r00, r01, r02, r03), (_, r11, r12, r13), (_, _, r22, r23), (_, _, _, r33) = r
    full = ((p00, p01, p02, p03), (p01, p11, p12, p13), (p02, p12, p22, p23), (p03, p13, p23, p33))
    return _factor4(p00 + r00, p01 + r01, p02 + r02, p03 + r03, p11 + r11, p12 + r12, p13 + r13,
                    p22 + r22, p23 + r23, p33 + r33,
                    (z[0] - x[0], z[1] - x[1], z[2] - x[2], z[3] - x[3]), full)


def radar_innovation(x: State, c: Packed, z: tuple[float, float, float], u0: float, u1: float,
                     r: tuple[tuple[float, ...], ...] | list[list[float]]) -> Innovation:
    """The innovation of the radar measurement ``[x, y, u . v]`` (``H`` rows ``e0``,
    ``e1`` and ``(0, 0, u0, u1)``) with covariance ``r`` (3x3 rows; upper triangle read).

    Raises :class:`numpy.linalg.LinAlgError` when ``S`` is not positive definite.
    """
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = c
    h02, h12 = u0 * p02 + u1 * p03, u0 * p12 + u1 * p13
    h22, h32 = u0 * p22 + u1 * p23, u0 * p23 + u1 * p33
    (r00, r01, r02), (_, r11, r12), (_, _, r22) = r
    return _factor3(p00 + r00, p01 + r01, h02 + r02, p11 + r11, h12 + r12,
                    u0 * h22 + u1 * h32 + r22,
                    z[0] - x[0], z[1] - x[1], z[2] - (u0 * x[2] + u1 * x[3]),
                    ((p00, p01, h02), (p01, p11, h12), (p02, p12, h22), (p03, p13, h32)))


def _solve_rows(low: tuple[float, ...], pht: tuple[tuple[float, ...], ...]
                ) -> list[tuple[float, ...]]:
    """``W_i = L^-1 (P H^T)_i`` for the four rows of ``P H^T``."""
    if len(low) == 10:
        l00, l10, l11, l20, l21, l22, l30, l31, l32, l33 = low
        out4 = []
        for b0, b1, b2, b3 in pht:
            q0 = b0 / l00
            q1 = (b1 - l10 * q0) / l11
            q2 = (b2 - l20 * q0 - l21 * q1) / l22
            out4.append((q0, q1, q2, (b3 - l30 * q0 - l31 * q1 - l32 * q2) / l33))
        return out4
    if len(low) == 6:
        l00, l10, l11, l20, l21, l22 = low
        out3 = []
        for b0, b1, b2 in pht:
            q0 = b0 / l00
            q1 = (b1 - l10 * q0) / l11
            out3.append((q0, q1, (b2 - l20 * q0 - l21 * q1) / l22))
        return out3
    l00, l10, l11 = low
    out2 = []
    for b0, b1 in pht:
        q0 = b0 / l00
        out2.append((q0, (b1 - l10 * q0) / l11))
    return out2


def update(x: State, c: Packed, innov: Innovation) -> tuple[State, Packed]:
    """The Kalman update of ``(x, c)`` with ``innov`` (see the module docstring)."""
    w = innov.w
    a0, a1, a2, a3 = _solve_rows(innov.low, innov.pht)
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = c
    if len(w) == 4:
        w0, w1, w2, w3 = w
        (a00, a01, a02, a03), (a10, a11, a12, a13) = a0, a1
        (a20, a21, a22, a23), (a30, a31, a32, a33) = a2, a3
        return (x[0] + (a00 * w0 + a01 * w1 + a02 * w2 + a03 * w3),
                x[1] + (a10 * w0 + a11 * w1 + a12 * w2 + a13 * w3),
                x[2] + (a20 * w0 + a21 * w1 + a22 * w2 + a23 * w3),
                x[3] + (a30 * w0 + a31 * w1 + a32 * w2 + a33 * w3)), (
            p00 - (a00 * a00 + a01 * a01 + a02 * a02 + a03 * a03),
            p01 - (a00 * a10 + a01 * a11 + a02 * a12 + a03 * a13),
            p02 - (a00 * a20 + a01 * a21 + a02 * a22 + a03 * a23),
            p03 - (a00 * a30 + a01 * a31 + a02 * a32 + a03 * a33),
            p11 - (a10 * a10 + a11 * a11 + a12 * a12 + a13 * a13),
            p12 - (a10 * a20 + a11 * a21 + a12 * a22 + a13 * a23),
            p13 - (a10 * a30 + a11 * a31 + a12 * a32 + a13 * a33),
            p22 - (a20 * a20 + a21 * a21 + a22 * a22 + a23 * a23),
            p23 - (a20 * a30 + a21 * a31 + a22 * a32 + a23 * a33),
            p33 - (a30 * a30 + a31 * a31 + a32 * a32 + a33 * a33))
    if len(w) == 3:
        w0, w1, w2 = w
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22), (a30, a31, a32) = a0, a1, a2, a3
        return (x[0] + (a00 * w0 + a01 * w1 + a02 * w2), x[1] + (a10 * w0 + a11 * w1 + a12 * w2),
                x[2] + (a20 * w0 + a21 * w1 + a22 * w2), x[3] + (a30 * w0 + a31 * w1 + a32 * w2)), (
            p00 - (a00 * a00 + a01 * a01 + a02 * a02), p01 - (a00 * a10 + a01 * a11 + a02 * a12),
            p02 - (a00 * a20 + a01 * a21 + a02 * a22), p03 - (a00 * a30 + a01 * a31 + a02 * a32),
            p11 - (a10 * a10 + a11 * a11 + a12 * a12), p12 - (a10 * a20 + a11 * a21 + a12 * a22),
            p13 - (a10 * a30 + a11 * a31 + a12 * a32), p22 - (a20 * a20 + a21 * a21 + a22 * a22),
            p23 - (a20 * a30 + a21 * a31 + a22 * a32), p33 - (a30 * a30 + a31 * a31 + a32 * a32))
    w0, w1 = w
    (a00, a01), (a10, a11), (a20, a21), (a30, a31) = a0, a1, a2, a3
    return (x[0] + (a00 * w0 + a01 * w1), x[1] + (a10 * w0 + a11 * w1),
            x[2] + (a20 * w0 + a21 * w1), x[3] + (a30 * w0 + a31 * w1)), (
        p00 - (a00 * a00 + a01 * a01), p01 - (a00 * a10 + a01 * a11), p02 - (a00 * a20 + a01 * a21),
        p03 - (a00 * a30 + a01 * a31), p11 - (a10 * a10 + a11 * a11), p12 - (a10 * a20 + a11 * a21),
        p13 - (a10 * a30 + a11 * a31), p22 - (a20 * a20 + a21 * a21), p23 - (a20 * a30 + a21 * a31),
        p33 - (a30 * a30 + a31 * a31))

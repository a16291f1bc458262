"""Linear Kalman filter pieces for a 2-D constant-velocity model.

State ``[x, y, vx, vy]`` (m, m, m/s, m/s).  The process noise is the continuous
white-acceleration model: acceleration is white noise with power spectral density
``accel_psd`` (m^2/s^3) on each axis, or, with ``cross_psd`` and ``yaw_rad``, ``accel_psd``
along the direction ``yaw_rad`` and ``cross_psd`` across it (a road vehicle's lateral
manoeuvres -- a lane change -- are quicker than its along-track speed changes would let a
single isotropic value follow).  Functions are pure: they return new arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "STATE_DIM",
    "Innovation",
    "transition_matrix",
    "process_noise",
    "predict",
    "innovation",
    "update",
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


def transition_matrix(dt_s: float) -> np.ndarray:
    """State transition over ``dt_s`` seconds (negative values retrodict)."""
    f = np.eye(STATE_DIM)
    f[0, 2] = dt_s
    f[1, 3] = dt_s
    return f


def process_noise(dt_s: float, accel_psd: float, cross_psd: float | None = None,
                  yaw_rad: float = 0.0) -> np.ndarray:
    """Discretised white-acceleration noise over ``|dt_s|`` seconds: ``accel_psd`` on both
    axes, or ``accel_psd`` along ``yaw_rad`` and ``cross_psd`` across it."""
    dt = abs(dt_s)
    if cross_psd is None:
        axis = accel_psd * np.eye(2)
    else:
        c, s = np.cos(yaw_rad), np.sin(yaw_rad)
        along, across = np.array([c, s]), np.array([-s, c])
        axis = accel_psd * np.outer(along, along) + cross_psd * np.outer(across, across)
    q = np.zeros((4, 4))
    q[:2, :2] = axis * dt ** 3 / 3.0
    q[:2, 2:] = q[2:, :2] = axis * dt ** 2 / 2.0
    q[2:, 2:] = axis * dt
    return q


def predict(x: np.ndarray, p: np.ndarray, dt_s: float, accel_psd: float,
            cross_psd: float | None = None, yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Propagate state and covariance by ``dt_s`` seconds (see :func:`process_noise`)."""
    f = transition_matrix(dt_s)
    p_new = f @ p @ f.T + process_noise(dt_s, accel_psd, cross_psd, yaw_rad)
    return f @ x, 0.5 * (p_new + p_new.T)


def innovation(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray
               ) -> Innovation:
    """Residual of measurement ``z = h x + noise(r)`` against the state ``(x, p)``."""
    y = z - h @ x
    s = h @ p @ h.T + r
    s = 0.5 * (s + s.T)
    sign, log_det = np.linalg.slogdet(s)
    if sign <= 0:
        raise np.linalg.LinAlgError("innovation covariance is not positive definite")
    nis = float(y @ np.linalg.solve(s, y))
    return Innovation(residual=y, covariance=s, nis=nis, log_det_s=float(log_det))


def update(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray,
           innov: Innovation | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Kalman measurement update (Joseph form, so ``p`` stays symmetric positive definite)."""
    if innov is None:
        innov = innovation(x, p, z, h, r)
    gain = np.linalg.solve(innov.covariance, h @ p).T  # P H^T S^-1 (S symmetric)
    x_new = x + gain @ innov.residual
    i_kh = np.eye(len(x)) - gain @ h
    p_new = i_kh @ p @ i_kh.T + gain @ r @ gain.T
    return x_new, 0.5 * (p_new + p_new.T)

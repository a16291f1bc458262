"""Rigid transforms: a translation and a unit quaternion (x, y, z, w), as in tf2.

A :class:`Transform` ``T`` maps a point in the *child* frame into the *parent* frame:
``p_parent = R(q) @ p_child + t``.  :class:`StampedTransform` adds the frame names and a
time stamp (seconds of the context clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from carma.environment.transform.errors import InvalidTransform

__all__ = [
    "Transform",
    "StampedTransform",
    "check_link",
    "quaternion_from_yaw",
    "quaternion_from_matrix",
    "quaternion_to_matrix",
    "quaternion_multiply",
    "slerp",
]

_IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)


def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quaternion_from_yaw(yaw_rad: float) -> np.ndarray:
    """Rotation about +z by ``yaw_rad``."""
    return np.array([0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)])


def quaternion_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_from_matrix(m) -> np.ndarray:
    """Unit quaternion of a 3x3 rotation matrix (Shepperd's method, numerically stable)."""
    m = np.asarray(m, dtype=float)
    if m.shape != (3, 3):
        raise InvalidTransform(f"rotation matrix must be 3x3, got {m.shape}")
    if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) < 0:
        raise InvalidTransform("matrix is not a proper rotation (orthonormal, det +1)")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def slerp(q0, q1, fraction: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions (shortest path)."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + fraction * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(dot, 1.0))
    s = math.sin(theta)
    return (math.sin((1 - fraction) * theta) * q0 + math.sin(fraction * theta) * q1) / s


@dataclass(frozen=True, slots=True, eq=False)
class Transform:
    """Translation (m) and rotation (unit quaternion x, y, z, w) from child to parent."""

    translation: np.ndarray
    rotation: np.ndarray

    def __init__(self, translation=(0.0, 0.0, 0.0), rotation=_IDENTITY_Q) -> None:
        t = np.array(translation, dtype=float).reshape(-1)
        q = np.array(rotation, dtype=float).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise InvalidTransform(f"translation must be 3 finite numbers, got {t.tolist()}")
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise InvalidTransform(f"rotation must be a quaternion of 4 finite numbers, got {q.tolist()}")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-3:
            raise InvalidTransform(f"rotation quaternion must have unit length, got |q| = {norm:.6f}")
        q = q / norm
        t.setflags(write=False)
        q.setflags(write=False)
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "rotation", q)

    @classmethod
    def identity(cls) -> "Transform":
        return cls()

    @classmethod
    def from_matrix(cls, rotation_matrix, translation) -> "Transform":
        return cls(translation, quaternion_from_matrix(rotation_matrix))

    @classmethod
    def from_planar(cls, x_m: float, y_m: float, yaw_rad: float, z_m: float = 0.0) -> "Transform":
        return cls((x_m, y_m, z_m), quaternion_from_yaw(yaw_rad))

    def matrix(self) -> np.ndarray:
        """3x3 rotation matrix."""
        return quaternion_to_matrix(self.rotation)

    def apply(self, points) -> np.ndarray:
        """Map point(s) of shape (3,) or (N, 3) from the child frame to the parent frame."""
        p = np.asarray(points, dtype=float)
        return p @ self.matrix().T + self.translation

    def rotate(self, vectors) -> np.ndarray:
        """Rotate direction vector(s) (velocities): no translation."""
        return np.asarray(vectors, dtype=float) @ self.matrix().T

    def compose(self, other: "Transform") -> "Transform":
        """``self * other``: first ``other`` (grandchild -> child), then ``self`` (child -> parent)."""
        q = quaternion_multiply(self.rotation, other.rotation)
        t = self.matrix() @ other.translation + self.translation
        return Transform(t, q / np.linalg.norm(q))

    def __mul__(self, other: "Transform") -> "Transform":
        return self.compose(other)

    def inverse(self) -> "Transform":
        x, y, z, w = self.rotation
        q_inv = np.array([-x, -y, -z, w])
        t = -(quaternion_to_matrix(q_inv) @ self.translation)
        return Transform(t, q_inv)

    def interpolate(self, other: "Transform", fraction: float) -> "Transform":
        """Linear in translation, spherical in rotation; ``fraction`` 0 gives self, 1 other."""
        t = self.translation + fraction * (other.translation - self.translation)
        return Transform(t, slerp(self.rotation, other.rotation, fraction))

    def yaw_rad(self) -> float:
        """Rotation about z (meaningful for planar transforms)."""
        x, y, z, w = self.rotation
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def almost_equal(self, other: "Transform", tol_m: float = 1e-9, tol_rad: float = 1e-9) -> bool:
        if not np.allclose(self.translation, other.translation, atol=tol_m, rtol=0):
            return False
        dot = abs(float(np.dot(self.rotation, other.rotation)))
        return 2.0 * math.acos(min(dot, 1.0)) <= tol_rad

    def __repr__(self) -> str:
        t = ", ".join(f"{v:.6g}" for v in self.translation)
        q = ", ".join(f"{v:.6g}" for v in self.rotation)
        return f"Transform(translation=({t}), rotation=({q}))"


@dataclass(frozen=True, slots=True)
class StampedTransform:
    """``transform`` maps ``child_frame`` coordinates into ``parent_frame`` at ``stamp_s``."""

    parent_frame: str
    child_frame: str
    stamp_s: float
    transform: Transform

    def __post_init__(self) -> None:
        check_link(self.parent_frame, self.child_frame, self.stamp_s)


def check_link(parent_frame: str, child_frame: str, stamp_s: float) -> None:
    """What :class:`StampedTransform` checks of its frames and stamp (raises
    :class:`InvalidTransform`)."""
    for name, value in (("parent_frame", parent_frame), ("child_frame", child_frame)):
        if not isinstance(value, str) or not value.strip("/"):
            raise InvalidTransform(f"{name} must be a non-empty frame name, got {value!r}")
    if parent_frame.strip("/") == child_frame.strip("/"):
        raise InvalidTransform(f"frame {child_frame!r} cannot be its own parent")
    if not math.isfinite(stamp_s):
        raise InvalidTransform(f"stamp of {parent_frame}->{child_frame} is not finite")

"""Collision detection between vehicle footprints (oriented rectangles in the map plane).

A broad phase keeps pairs whose centres are closer than the sum of their half
diagonals; the separating-axis test then decides overlap for all kept pairs at once.
"""

from __future__ import annotations

import numpy as np

__all__ = ["rectangles_overlap", "overlapping_pairs"]


def rectangles_overlap(c1: np.ndarray, yaw1: np.ndarray, len1: np.ndarray, wid1: np.ndarray,
                       c2: np.ndarray, yaw2: np.ndarray, len2: np.ndarray,
                       wid2: np.ndarray) -> np.ndarray:
    """Whether oriented rectangles overlap (vectorised over pairs).

    ``c*`` are centres of shape (k, 2) in metres, ``yaw*`` the long-axis direction (rad),
    ``len*``/``wid*`` full length and width (m).  Touching edges count as overlap.
    """
    c1 = np.atleast_2d(np.asarray(c1, dtype=float))
    c2 = np.atleast_2d(np.asarray(c2, dtype=float))
    yaw1 = np.atleast_1d(np.asarray(yaw1, dtype=float))
    yaw2 = np.atleast_1d(np.asarray(yaw2, dtype=float))
    # unit vectors along (u) and across (v) each rectangle, as x / y columns
    cos1, sin1, cos2, sin2 = np.cos(yaw1), np.sin(yaw1), np.cos(yaw2), np.sin(yaw2)
    u1, v1 = (cos1, sin1), (-sin1, cos1)
    u2, v2 = (cos2, sin2), (-sin2, cos2)
    hl1, hw1 = np.asarray(len1) / 2.0, np.asarray(wid1) / 2.0
    hl2, hw2 = np.asarray(len2) / 2.0, np.asarray(wid2) / 2.0
    dx, dy = c2[:, 0] - c1[:, 0], c2[:, 1] - c1[:, 1]
    overlap = np.ones(len(dx), dtype=bool)
    for ax, ay in (u1, v1, u2, v2):  # separating axes: both rectangles' sides
        r1 = hl1 * np.abs(u1[0] * ax + u1[1] * ay) + hw1 * np.abs(v1[0] * ax + v1[1] * ay)
        r2 = hl2 * np.abs(u2[0] * ax + u2[1] * ay) + hw2 * np.abs(v2[0] * ax + v2[1] * ay)
        overlap &= np.abs(dx * ax + dy * ay) <= r1 + r2
    return overlap


def overlapping_pairs(centres: np.ndarray, yaw: np.ndarray, length: np.ndarray,
                      width: np.ndarray) -> list[tuple[int, int]]:
    """Index pairs ``(i, j)``, ``i < j``, of footprints that overlap."""
    n = len(centres)
    if n < 2:
        return []
    centres = np.asarray(centres, dtype=float)
    radius = 0.5 * np.hypot(length, width)
    order = np.argsort(centres[:, 0])
    xs = centres[order, 0]
    reach = 2.0 * float(np.max(radius))
    # sweep along x: candidate partners of each vehicle lie within ``reach`` in x
    hi = np.searchsorted(xs, xs + reach, side="right")
    counts = hi - np.arange(n) - 1
    if counts.sum() == 0:
        return []
    ii = np.repeat(np.arange(n), counts)
    offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    jj = ii + 1 + offsets
    a, b = order[ii], order[jj]
    near = np.hypot(*(centres[a] - centres[b]).T) <= radius[a] + radius[b]
    a, b = a[near], b[near]
    if len(a) == 0:
        return []
    hit = rectangles_overlap(centres[a], yaw[a], length[a], width[a],
                             centres[b], yaw[b], length[b], width[b])
    return sorted((int(min(x, y)), int(max(x, y))) for x, y in zip(a[hit], b[hit]))

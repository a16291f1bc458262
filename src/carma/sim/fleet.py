"""Every vehicle in the world as one struct of arrays with named, typed columns.

:class:`Fleet` keeps one numpy column per vehicle attribute (position, plant, IDM and
MOBIL parameters, lane-change progress, pedals, flags), so the step phases
(:mod:`carma.sim.phases`) work on whole columns at once.  Row ``k`` of every column is
vehicle ``names[k]``; rows are in insertion order and removing vehicles keeps that order.

Storage: each column is a view of the first ``len(fleet)`` rows of a buffer whose
capacity doubles when full, so adding a vehicle costs one row write per column (amortised
O(1)), not a copy of every column (``np.append``).  A phase that computes a column anew
writes it back in place (``fleet.v_mps[:] = v_new``); a column must never be rebound to
another array (it would detach from the buffer), which :meth:`Fleet.__setattr__` refuses.

Units are in the names.  ``s_m`` is the front bumper along the road, ``d_m`` the lateral
offset of the vehicle centre left of the road's reference line.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from carma.sim.errors import SimError

__all__ = ["Fleet", "FLEET_COLUMNS"]

#: (column, dtype, meaning).  The order is the order of :meth:`Fleet.append`'s keywords
#: in documentation only; every column must be given.
FLEET_COLUMNS: tuple[tuple[str, type, str], ...] = (
    # kinematics
    ("s_m", float, "front bumper along the road"),
    ("d_m", float, "lateral offset of the centre, left of the reference line"),
    ("v_mps", float, "speed"),
    ("a_mps2", float, "acceleration at the wheels (after actuator lag and jerk limit)"),
    ("a_cmd_mps2", float, "commanded acceleration of the last step (before the plant)"),
    ("rel_yaw_rad", float, "yaw relative to the road (lateral motion of a lane change)"),
    ("yaw_rad", float, "ENU yaw of the body"),
    ("yaw_rate_rps", float, "yaw rate over the last step"),
    # body and plant
    ("length_m", float, "body length"),
    ("width_m", float, "body width"),
    ("accel_max_mps2", float, "plant acceleration limit"),
    ("decel_max_mps2", float, "plant deceleration limit (positive)"),
    ("jerk_mps3", float, "plant jerk limit"),
    ("tau_s", float, "first-order actuator lag (0: none)"),
    # car following (IDM)
    ("v0_mps", float, "own desired speed; NaN: v0_factor x the lane's speed limit"),
    ("v0_factor", float, "desired speed as a fraction of the speed limit"),
    ("headway_s", float, "IDM time headway T"),
    ("idm_accel_mps2", float, "IDM maximum acceleration a"),
    ("idm_decel_mps2", float, "IDM comfortable deceleration b"),
    ("min_gap_m", float, "IDM minimum gap s0"),
    ("idm_delta", float, "IDM acceleration exponent"),
    # lane changing (MOBIL)
    ("politeness", float, "MOBIL politeness p"),
    ("safe_decel_mps2", float, "MOBIL safe deceleration b_safe"),
    ("threshold_mps2", float, "MOBIL threshold"),
    ("keep_right_mps2", float, "MOBIL keep-right bias"),
    ("mobil_lc_duration_s", float, "duration of a lane change MOBIL starts"),
    ("cooldown_s", float, "least time between the end of one lane change and the next"),
    ("cooldown_until_s", float, "world time before which MOBIL does not consider a change"),
    ("lc_progress", float, "fraction of the lane change in progress done (0..1)"),
    ("lc_duration_s", float, "duration of the lane change in progress"),
    # bookkeeping
    ("distance_m", float, "distance driven in the world"),
    ("time_in_s", float, "time spent in the world"),
    ("brake", float, "brake pedal 0..1"),
    ("throttle", float, "throttle pedal 0..1"),
    ("uid", np.int64, "numeric id (unique for the world's life)"),
    ("kind", np.int64, "KIND_TRAFFIC, KIND_HUMAN or KIND_CARMA"),
    ("lane", np.int64, "road lane the vehicle is counted in"),
    ("lc_from", np.int64, "lane a lane change starts from (the lane when not changing)"),
    ("lc_to", np.int64, "target lane of the lane change in progress; -1: none"),
    ("mobil", bool, "changes lanes on its own (MOBIL)"),
    ("crashed", bool, "halted by a collision"),
    ("robotic", bool, "driven by the robotic controller this step"),
)

_COLUMN_NAMES = frozenset(name for name, _, _ in FLEET_COLUMNS)
_INITIAL_CAPACITY = 16


class Fleet:
    """Struct of arrays of every vehicle in the world (see the module docstring)."""

    # kinematics
    s_m: np.ndarray
    d_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    a_cmd_mps2: np.ndarray
    rel_yaw_rad: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_rps: np.ndarray
    # body and plant
    length_m: np.ndarray
    width_m: np.ndarray
    accel_max_mps2: np.ndarray
    decel_max_mps2: np.ndarray
    jerk_mps3: np.ndarray
    tau_s: np.ndarray
    # IDM
    v0_mps: np.ndarray
    v0_factor: np.ndarray
    headway_s: np.ndarray
    idm_accel_mps2: np.ndarray
    idm_decel_mps2: np.ndarray
    min_gap_m: np.ndarray
    idm_delta: np.ndarray
    # MOBIL
    politeness: np.ndarray
    safe_decel_mps2: np.ndarray
    threshold_mps2: np.ndarray
    keep_right_mps2: np.ndarray
    mobil_lc_duration_s: np.ndarray
    cooldown_s: np.ndarray
    cooldown_until_s: np.ndarray
    lc_progress: np.ndarray
    lc_duration_s: np.ndarray
    # bookkeeping
    distance_m: np.ndarray
    time_in_s: np.ndarray
    brake: np.ndarray
    throttle: np.ndarray
    uid: np.ndarray
    kind: np.ndarray
    lane: np.ndarray
    lc_from: np.ndarray
    lc_to: np.ndarray
    mobil: np.ndarray
    crashed: np.ndarray
    robotic: np.ndarray

    def __init__(self, capacity: int = _INITIAL_CAPACITY) -> None:
        object.__setattr__(self, "_n", 0)
        object.__setattr__(self, "_buffers", {name: np.zeros(max(1, capacity), dtype=dtype)
                                              for name, dtype, _ in FLEET_COLUMNS})
        object.__setattr__(self, "names", [])
        object.__setattr__(self, "_row", {})
        self._reslice()

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _COLUMN_NAMES:
            raise SimError(f"Fleet.{name} is a column view: write it in place "
                           f"(fleet.{name}[:] = ...), never rebind it")
        object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return self._n

    @property
    def capacity(self) -> int:
        """Rows allocated (grows by doubling)."""
        return len(next(iter(self._buffers.values())))

    def _reslice(self) -> None:
        n = self._n
        for name, buf in self._buffers.items():
            object.__setattr__(self, name, buf[:n])

    def row(self, name: str) -> int | None:
        """Row of vehicle ``name``, or None when it is not in the fleet."""
        return self._row.get(name)

    def __contains__(self, name: object) -> bool:
        return name in self._row

    def append(self, name: str, **values: Any) -> int:
        """Add one vehicle (every column by keyword); returns its row."""
        if name in self._row:
            raise SimError(f"fleet: vehicle {name!r} is already present")
        missing = _COLUMN_NAMES - values.keys()
        extra = values.keys() - _COLUMN_NAMES
        if missing or extra:
            raise SimError(f"fleet.append({name!r}): missing columns {sorted(missing)}, "
                           f"unknown {sorted(extra)}")
        n = self._n
        if n == self.capacity:
            grown = {}
            for col, buf in self._buffers.items():
                new = np.zeros(2 * len(buf), dtype=buf.dtype)
                new[:n] = buf[:n]
                grown[col] = new
            object.__setattr__(self, "_buffers", grown)
        for col, buf in self._buffers.items():
            buf[n] = values[col]
        object.__setattr__(self, "_n", n + 1)
        self.names.append(name)
        self._row[name] = n
        self._reslice()
        return n

    def keep(self, mask: np.ndarray) -> None:
        """Keep the rows where ``mask`` is true (order preserved), drop the others."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self._n,):
            raise SimError(f"fleet.keep: mask of shape {mask.shape} for {self._n} vehicles")
        m = int(np.count_nonzero(mask))
        for buf in self._buffers.values():
            buf[:m] = buf[:self._n][mask]
        names = [n for n, k in zip(self.names, mask.tolist()) if k]
        object.__setattr__(self, "_n", m)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_row", {n: k for k, n in enumerate(names)})
        self._reslice()

    def second_lane(self) -> np.ndarray:
        """The other lane a vehicle changing lanes occupies (-1 when not changing)."""
        changing = self.lc_to >= 0
        other = np.where(self.lane == self.lc_from, self.lc_to, self.lc_from)
        return np.where(changing, other, -1)

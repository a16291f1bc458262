"""J1939 PGN reader (the heavy truck's vehicle bus), in the CAN driver's configuration style.

SAE J1939 frames use 29-bit identifiers: priority (3 bits), extended data page and data
page (1 + 1), PDU format PF (8), PDU specific PS (8) and the sender's source address SA
(8).  The parameter group number is ``EDP DP PF PS`` for broadcast groups (PF >= 240) and
``EDP DP PF 00`` for addressed ones (PS is then the destination).  A J1939 DBC names one
identifier per message, with some priority and source address; a real truck sends the
same PGN from whichever ECU owns it, at its own priority, so this reader matches frames
by PGN and ignores priority and (unless ``source_addresses`` is set) source address.

:class:`J1939CanDriver` (registry ``hw_j1939``) is :class:`HardwareCanDriver` with that
lookup: the same ``signals`` map (e.g. wheel-based vehicle speed, SPN 84, in CCVS1 PGN
65265), the same ``carma_msgs/CanVehicleData`` on ``can/vehicle_data``.  Multi-packet
transport (TP.CM/TP.DT, PGNs longer than 8 bytes) is not assembled: the groups CARMA
reads are single-frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from carma.drivers.errors import DriverConfigError
from carma.drivers.hardware.can_bus import UNUSED, HardwareCanDriver, HardwareCanParams

__all__ = ["pgn_of", "source_address_of", "priority_of", "J1939CanParams", "J1939CanDriver"]


def pgn_of(can_id: int) -> int:
    """Parameter group number of a 29-bit J1939 identifier."""
    pf = (can_id >> 16) & 0xFF
    edp_dp = (can_id >> 24) & 0x3
    ps = (can_id >> 8) & 0xFF
    return (edp_dp << 16) | (pf << 8) | (ps if pf >= 240 else 0)


def source_address_of(can_id: int) -> int:
    """The sender's source address (the identifier's low byte)."""
    return can_id & 0xFF


def priority_of(can_id: int) -> int:
    """The frame's priority, 0 (highest) to 7."""
    return (can_id >> 26) & 0x7


@dataclass
class J1939CanParams(HardwareCanParams):
    source_addresses: list[int] = field(default_factory=list, metadata={
        "help": "accept each PGN only from these source addresses (empty: from any ECU)"})


class J1939CanDriver(HardwareCanDriver):
    """Heavy-truck vehicle bus (capability ``can``): DBC messages matched by PGN."""

    Params = J1939CanParams

    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        for address in self.params.source_addresses:
            if not 0 <= address <= 253:
                raise DriverConfigError(f"driver {self.name}: key 'source_addresses': {address} is not a "
                                        f"J1939 source address (0..253)")
        used = super().configure_signals(db)
        self._by_pgn: dict[int, Any] = {}
        self._dbc_pgns: set[int] = set()
        for message in db.messages:
            if message.is_extended_frame:
                self._dbc_pgns.add(pgn_of(message.frame_id))
        for message, _required in used:
            if not message.is_extended_frame:
                raise DriverConfigError(f"driver {self.name}: message {message.name!r} has an 11-bit id; "
                                        f"J1939 messages have 29-bit ids")
            pgn = pgn_of(message.frame_id)
            other = self._by_pgn.get(pgn)
            if other is not None and other is not message:
                raise DriverConfigError(f"driver {self.name}: messages {other.name!r} and {message.name!r} "
                                        f"are both PGN {pgn}")
            self._by_pgn[pgn] = message
        self._sources = frozenset(self.params.source_addresses)
        return used

    def lookup(self, arbitration_id: int, is_extended: bool) -> Any:
        if not is_extended:
            return None
        pgn = pgn_of(arbitration_id)
        message = self._by_pgn.get(pgn)
        if message is None:
            return UNUSED if pgn in self._dbc_pgns else None
        if self._sources and source_address_of(arbitration_id) not in self._sources:
            return UNUSED
        return message

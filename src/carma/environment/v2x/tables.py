"""Id tables that select the content type of J2735 open types.

``MESSAGE_TYPES`` maps the MessageFrame ``messageId`` (DSRCmsgID) to the message type,
``PARTII_TYPES`` maps the BSM ``partII-Id``, and ``REGIONAL_TYPES`` maps, per type that
holds a ``regional`` extension, the ``regionId`` (2 = addGrpB, 3 = addGrpC, 128 = CARMA's
addGrpCarma) to the content type.  Names refer to types of the bundled schema
(``asn/carma_j2735_subset.asn``).
"""

from __future__ import annotations

from typing import Final

MAP_DATA: Final = 18
SPAT: Final = 19
BASIC_SAFETY_MESSAGE: Final = 20
TRAVELER_INFORMATION: Final = 31
MOBILITY_REQUEST: Final = 240
MOBILITY_RESPONSE: Final = 241
MOBILITY_PATH: Final = 242
MOBILITY_OPERATION: Final = 243

#: DSRC PSID of CARMA's mobility messages and of the standard messages.
PSID_MOBILITY: Final = 0xBFEE
PSID_BSM: Final = 0x20
PSID_SPAT: Final = 0x8002
PSID_MAP: Final = 0xE0000017
PSID_TIM: Final = 0x8003

MESSAGE_TYPES: Final[dict[int, str]] = {
    MAP_DATA: "MapData",
    SPAT: "SPAT",
    BASIC_SAFETY_MESSAGE: "BasicSafetyMessage",
    TRAVELER_INFORMATION: "TravelerInformation",
    MOBILITY_REQUEST: "TestMessage00",
    MOBILITY_RESPONSE: "TestMessage01",
    MOBILITY_PATH: "TestMessage02",
    MOBILITY_OPERATION: "TestMessage03",
}

#: Short names used by the CLI and the node.
MESSAGE_NAMES: Final[dict[int, str]] = {
    MAP_DATA: "MAP",
    SPAT: "SPAT",
    BASIC_SAFETY_MESSAGE: "BSM",
    TRAVELER_INFORMATION: "TIM",
    MOBILITY_REQUEST: "MobilityRequest",
    MOBILITY_RESPONSE: "MobilityResponse",
    MOBILITY_PATH: "MobilityPath",
    MOBILITY_OPERATION: "MobilityOperation",
}

PARTII_TYPES: Final[dict[int, str]] = {
    0: "VehicleSafetyExtensions",
    1: "SpecialVehicleExtensions",
    2: "SupplementalVehicleExtensions",
}

ADD_GRP_B: Final = 2
ADD_GRP_C: Final = 3
#: CARMA's own region (carma-messenger): the BSM carries its route's destination points.
ADD_GRP_CARMA: Final = 128

REGIONAL_TYPES: Final[dict[str, dict[int, str]]] = {
    "BasicSafetyMessage": {ADD_GRP_CARMA: "BasicSafetyMessage-addGrpCarma"},
    "ConnectionManeuverAssist": {ADD_GRP_C: "GrpC-ConnectionManeuverAssist"},
    "IntersectionState": {ADD_GRP_C: "GrpC-IntersectionState"},
    "LaneDataAttribute": {ADD_GRP_B: "GrpB-LaneDataAttribute"},
    "MovementEvent": {ADD_GRP_B: "GrpB-MovementEvent"},
    "NodeOffsetPointXY": {ADD_GRP_B: "GrpB-NodeOffsetPointXY"},
    "Position3D": {ADD_GRP_B: "GrpB-Position3D", ADD_GRP_C: "GrpC-Position3D"},
    "RestrictionUserType": {ADD_GRP_C: "GrpC-RestrictionUserType"},
    "MapData": {ADD_GRP_C: "GrpC-MapData"},
}


def open_tables() -> dict[str, dict[int, str]]:
    """The tables in the form the UPER compiler takes (``region:<Owner>`` keys)."""
    tables: dict[str, dict[int, str]] = {"message": dict(MESSAGE_TYPES), "partII": dict(PARTII_TYPES)}
    for owner, table in REGIONAL_TYPES.items():
        tables[f"region:{owner}"] = dict(table)
    return tables

"""CapabilityModel: every provider state x every capability row, reasons and the table."""

from __future__ import annotations

import pytest

from carma.interface_manager.capability import (
    DEFAULT_SYSTEM_CAPABILITIES,
    SYSTEM_CAPABILITIES,
    CapabilityModel,
    parse_system_capabilities,
)
from carma.interface_manager.errors import InterfaceManagerConfigError
from carma.interface_manager.monitor import DriverRecord

OFF, OK, DEG, FAULT = 0, 1, 2, 3
PROVIDERS = {
    "position": ("/veh1/drivers/gnss", ["position"]),
    "forward_sensing": ("/veh1/drivers/radar", ["sensor"]),
    "lon_control": ("/veh1/drivers/controller", ["lon_controller"]),
    "lat_control": ("/veh1/drivers/steering", ["lat_controller"]),
    "v2x": ("/veh1/drivers/dsrc", ["comms", "dsrc"]),
    "cellular": ("/veh1/drivers/cellular", ["comms", "cellular"]),
}


def record(name: str, caps: list[str], status: int, message: str = "", lost: bool = False) -> DriverRecord:
    return DriverRecord(name=name, capabilities=tuple(caps), api=(), status=status, message=message,
                        first_seen_s=0.0, last_seen_s=0.0, silence_timeout_s=3.0, critical=False, lost=lost)


def all_ok(**replace: DriverRecord | None) -> list[DriverRecord]:
    out = []
    for cap, (name, caps) in PROVIDERS.items():
        if cap in replace:
            if replace[cap] is not None:
                out.append(replace[cap])
        else:
            out.append(record(name, caps, OK))
    return out


# provider state -> (available, reason prefix or None)
PROVIDER_STATES = {
    "operational": (lambda n, c: record(n, c, OK), True, None),
    "degraded": (lambda n, c: record(n, c, DEG, "slow"), True, "{cap} degraded: {name} DEGRADED: slow"),
    "fault": (lambda n, c: record(n, c, FAULT, "no data for 0.6 s"), False, "{cap}: {name} FAULT: no data for 0.6 s"),
    "off": (lambda n, c: record(n, c, OFF, "POST running"), False, "{cap}: {name} OFF: POST running"),
    "silent": (lambda n, c: record(n, c, OK, lost=True), False, "{cap}: {name} LOST: silent for more than 3 s"),
    "absent": (lambda n, c: None, False, "{cap}: {missing}"),
}
CASES = [(cap, state) for cap in SYSTEM_CAPABILITIES for state in PROVIDER_STATES]


@pytest.mark.parametrize("cap,state", CASES, ids=[f"{c}-{s}" for c, s in CASES])
def test_capability_x_provider_state(cap: str, state: str) -> None:
    make, available, reason = PROVIDER_STATES[state]
    name, caps = PROVIDERS[cap]
    snap = CapabilityModel().evaluate(all_ok(**{cap: make(name, caps)}))
    assert snap[cap] is available
    others = [c for c in SYSTEM_CAPABILITIES if c != cap]
    assert all(snap[c] for c in others)
    expected = [] if reason is None else [
        reason.format(cap=cap, name=name, missing=DEFAULT_SYSTEM_CAPABILITIES[cap].missing)]
    assert list(snap.reasons) == expected


def test_radar_disabled_means_no_forward_sensing_with_reason() -> None:
    snap = CapabilityModel().evaluate(all_ok(forward_sensing=None))
    assert not snap["forward_sensing"]
    assert snap.reasons == ("forward_sensing: no forward sensor driver",)
    assert snap.missing() == ["forward_sensing"]


def test_one_healthy_provider_is_enough_and_the_faulty_one_is_not_mentioned() -> None:
    drivers = all_ok() + [record("/veh1/drivers/lidar", ["sensor"], FAULT, "dead")]
    snap = CapabilityModel().evaluate(drivers)
    assert snap["forward_sensing"] and snap.reasons == ()


def test_degraded_not_accepted_when_the_row_says_so() -> None:
    table = parse_system_capabilities({"forward_sensing": {"accept_degraded": False}})
    name, caps = PROVIDERS["forward_sensing"]
    snap = CapabilityModel(table).evaluate(all_ok(forward_sensing=record(name, caps, DEG, "slow")))
    assert not snap["forward_sensing"]
    assert snap.reasons == (f"forward_sensing: {name} DEGRADED: slow",)


@pytest.mark.parametrize("bridge,available,reason", [
    ((True, ""), True, "position bridged by dead reckoning: /veh1/drivers/gnss FAULT: gap"),
    ((False, "host state position invalid (dead reckoning exhausted)"), False,
     "position: /veh1/drivers/gnss FAULT: gap; host state position invalid (dead reckoning exhausted)"),
    ((False, ""), False, "position: /veh1/drivers/gnss FAULT: gap"),
])
def test_position_outage_bridged_by_a_valid_host_state(bridge, available: bool, reason: str) -> None:
    gnss = record("/veh1/drivers/gnss", ["position"], FAULT, "gap")
    snap = CapabilityModel().evaluate(all_ok(position=gnss), bridge)
    assert snap["position"] is available and snap.reasons == (reason,)


def test_bridge_never_invents_a_missing_driver_or_bridges_other_capabilities() -> None:
    radar = record("/veh1/drivers/radar", ["sensor"], FAULT, "gap")
    snap = CapabilityModel().evaluate(all_ok(position=None, forward_sensing=radar), (True, ""))
    assert not snap["position"] and not snap["forward_sensing"]


def test_snapshot_key_changes_with_values_and_reasons() -> None:
    model = CapabilityModel()
    a = model.evaluate(all_ok())
    b = model.evaluate(all_ok())
    assert a.key() == b.key()
    name, caps = PROVIDERS["v2x"]
    c = model.evaluate(all_ok(v2x=record(name, caps, DEG, "slow")))
    assert c["v2x"] and c.key() != a.key()


def test_override_categories() -> None:
    table = parse_system_capabilities({"forward_sensing": {"categories": ["forward_radar"],
                                                           "missing": "no front radar"}})
    snap = CapabilityModel(table).evaluate(all_ok())
    assert not snap["forward_sensing"] and snap.reasons == ("forward_sensing: no front radar",)


@pytest.mark.parametrize("raw,match", [
    ({"radar": {}}, "unknown capability"),
    ({"forward_sensing": {"critical": True}}, "unknown key"),
    ({"forward_sensing": {"accept_degraded": "no"}}, "true/false"),
    ({"forward_sensing": {"categories": "sensor"}}, "categories"),
    ({"forward_sensing": {"categories": []}}, "categories"),
    ({"forward_sensing": 3}, "expected a mapping"),
])
def test_bad_table(raw, match: str) -> None:
    with pytest.raises(InterfaceManagerConfigError, match=match):
        parse_system_capabilities(raw)

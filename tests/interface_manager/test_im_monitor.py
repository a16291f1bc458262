"""InterfaceMonitor: every state with every event, plus readiness and query details."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from carma.interface_manager.errors import InterfaceManagerConfigError
from carma.interface_manager.health import parse_capability_table
from carma.interface_manager.monitor import AlertType, CapabilityHealth, ImState, InterfaceMonitor

OFF, OK, DEG, FAULT = 0, 1, 2, 3
C, C2, G, R, L = ("/veh1/drivers/controller", "/veh1/drivers/controller2", "/veh1/drivers/gnss",
                  "/veh1/drivers/radar", "/veh1/drivers/lidar")
CAPS = {C: ["lon_controller"], C2: ["lon_controller"], G: ["position"], R: ["sensor"], L: ["sensor"]}
API = {C: ["/veh1/drivers/controller/cmd"], C2: ["/veh1/drivers/controller2/cmd"], G: ["/veh1/drivers/gnss/fix"],
       R: ["/veh1/drivers/radar/objects"], L: ["/veh1/drivers/lidar/objects"]}
WAIT = 10.0


def report(m: InterfaceMonitor, name: str, status: int, t: float, message: str = "") -> list:
    return m.on_status(name, status, CAPS[name], API[name], message, t)


def keepalive(m: InterfaceMonitor, t: float, skip: tuple[str, ...] = ()) -> list:
    alerts = []
    for record in m.drivers():
        if record.name not in skip and not record.lost:
            alerts += m.on_status(record.name, record.status, record.capabilities, record.api, record.message, t)
    return alerts


# ------------------------------------------------------------------ states
def waiting() -> tuple[InterfaceMonitor, float]:
    m = InterfaceMonitor(WAIT)
    m.start(0.0)
    for name in (C, G, R):
        report(m, name, OK, 0.0)
    return m, 1.0


def ready() -> tuple[InterfaceMonitor, float]:
    m, _ = waiting()
    keepalive(m, 9.5)
    m.tick(WAIT)
    assert m.state is ImState.DRIVERS_READY
    return m, 11.0


def not_ready() -> tuple[InterfaceMonitor, float]:
    m = InterfaceMonitor(WAIT)
    m.start(0.0)
    for name in (G, R):
        report(m, name, OK, 0.0)
    keepalive(m, 9.5)
    m.tick(WAIT)
    assert m.state is ImState.NOT_READY
    return m, 11.0


def lost() -> tuple[InterfaceMonitor, float]:
    m, t = ready()
    report(m, C, FAULT, t)
    assert m.state is ImState.CAPABILITY_LOST
    return m, t + 0.5


def fatal() -> tuple[InterfaceMonitor, float]:
    m, t = not_ready()
    while m.state is ImState.NOT_READY:
        keepalive(m, t)
        m.tick(t)
        t += 0.5
    assert m.state is ImState.FATAL and t == pytest.approx(WAIT + 30.5)
    return m, t


STATES: dict[str, Callable[[], tuple[InterfaceMonitor, float]]] = {
    "waiting": waiting, "ready": ready, "not_ready": not_ready, "lost": lost, "fatal": fatal}


# ------------------------------------------------------------------ events
def silent(name: str) -> Callable[[InterfaceMonitor, float], list]:
    def event(m: InterfaceMonitor, t: float) -> list:
        t_s = m.driver(name).last_seen_s + 3.5
        alerts = keepalive(m, t_s - 0.1, skip=(name,))
        return alerts + m.tick(t_s)
    return event


def status(name: str, value: int) -> Callable[[InterfaceMonitor, float], list]:
    return lambda m, t: report(m, name, value, t, "boom" if value == FAULT else "")


def fault_then_recover(name: str) -> Callable[[InterfaceMonitor, float], list]:
    return lambda m, t: report(m, name, FAULT, t) + report(m, name, OK, t + 0.1)


def recover(name: str) -> Callable[[InterfaceMonitor, float], list]:
    return lambda m, t: report(m, name, OK, t)


def time_passes(m: InterfaceMonitor, t: float) -> list:
    alerts = []
    for k in range(1, 40):
        alerts += keepalive(m, t + k * 0.5)
        alerts += m.tick(t + k * 0.5)
    return alerts


EVENTS = {
    "controller_fault": status(C, FAULT),
    "controller_off": status(C, OFF),
    "controller_degraded": status(C, DEG),
    "controller_silent": silent(C),
    "controller_fault_then_recover": fault_then_recover(C),
    "controller_recovers": recover(C),
    "position_fault": status(G, FAULT),
    "radar_fault": status(R, FAULT),
    "radar_degraded": status(R, DEG),
    "radar_silent": silent(R),
    "new_sensor": status(L, OK),
    "new_controller": status(C2, OK),
    "new_controller_faulty": status(C2, FAULT),
    "time_passes": time_passes,
}

W, CA, F, NR, DR = AlertType.WARNING, AlertType.CAUTION, AlertType.FATAL, AlertType.NOT_READY, AlertType.DRIVERS_READY
S = ImState
CASES = [
    # state, event, state after, alert types raised
    ("waiting", "controller_fault", S.WAITING, [W]),
    ("waiting", "controller_off", S.WAITING, [W]),
    ("waiting", "controller_degraded", S.WAITING, [W]),
    ("waiting", "controller_silent", S.WAITING, [W]),
    ("waiting", "controller_fault_then_recover", S.WAITING, [W, CA]),
    ("waiting", "controller_recovers", S.WAITING, []),
    ("waiting", "position_fault", S.WAITING, [W]),
    ("waiting", "radar_fault", S.WAITING, [W]),
    ("waiting", "radar_degraded", S.WAITING, [W]),
    ("waiting", "radar_silent", S.WAITING, [W]),
    ("waiting", "new_sensor", S.WAITING, []),
    ("waiting", "new_controller", S.WAITING, []),
    ("waiting", "new_controller_faulty", S.WAITING, [W]),
    ("waiting", "time_passes", S.DRIVERS_READY, [DR]),
    ("ready", "controller_fault", S.CAPABILITY_LOST, [W]),
    ("ready", "controller_off", S.CAPABILITY_LOST, [W]),
    ("ready", "controller_degraded", S.DRIVERS_READY, [W]),
    ("ready", "controller_silent", S.CAPABILITY_LOST, [W]),
    ("ready", "controller_fault_then_recover", S.DRIVERS_READY, [W, CA, DR]),
    ("ready", "controller_recovers", S.DRIVERS_READY, []),
    ("ready", "position_fault", S.CAPABILITY_LOST, [W]),
    ("ready", "radar_fault", S.DRIVERS_READY, [W]),
    ("ready", "radar_degraded", S.DRIVERS_READY, [W]),
    ("ready", "radar_silent", S.DRIVERS_READY, [W]),
    ("ready", "new_sensor", S.DRIVERS_READY, []),
    ("ready", "new_controller", S.DRIVERS_READY, []),
    ("ready", "new_controller_faulty", S.DRIVERS_READY, [W]),
    ("ready", "time_passes", S.DRIVERS_READY, []),
    ("not_ready", "controller_fault", S.NOT_READY, [W]),
    ("not_ready", "controller_off", S.NOT_READY, []),
    ("not_ready", "controller_degraded", S.DRIVERS_READY, [W, DR]),
    ("not_ready", "controller_fault_then_recover", S.DRIVERS_READY, [W, CA, DR]),
    ("not_ready", "controller_recovers", S.DRIVERS_READY, [DR]),
    ("not_ready", "position_fault", S.NOT_READY, [W]),
    ("not_ready", "radar_fault", S.NOT_READY, [W]),
    ("not_ready", "radar_degraded", S.NOT_READY, [W]),
    ("not_ready", "radar_silent", S.NOT_READY, [W]),
    ("not_ready", "new_sensor", S.NOT_READY, []),
    ("not_ready", "new_controller", S.DRIVERS_READY, [DR]),
    ("not_ready", "new_controller_faulty", S.NOT_READY, [W]),
    ("not_ready", "time_passes", S.NOT_READY, []),
    ("lost", "controller_fault", S.CAPABILITY_LOST, []),
    ("lost", "controller_off", S.CAPABILITY_LOST, []),
    ("lost", "controller_degraded", S.DRIVERS_READY, [W, DR]),
    ("lost", "controller_silent", S.CAPABILITY_LOST, []),
    ("lost", "controller_fault_then_recover", S.DRIVERS_READY, [CA, DR]),
    ("lost", "controller_recovers", S.DRIVERS_READY, [CA, DR]),
    ("lost", "position_fault", S.CAPABILITY_LOST, [W]),
    ("lost", "radar_fault", S.CAPABILITY_LOST, [W]),
    ("lost", "radar_degraded", S.CAPABILITY_LOST, [W]),
    ("lost", "radar_silent", S.CAPABILITY_LOST, [W]),
    ("lost", "new_sensor", S.CAPABILITY_LOST, []),
    ("lost", "new_controller", S.DRIVERS_READY, [DR]),
    ("lost", "new_controller_faulty", S.CAPABILITY_LOST, [W]),
    ("lost", "time_passes", S.CAPABILITY_LOST, []),
    # FATAL is reached only by giving up on a controller that never came; it is latched.
    ("fatal", "controller_fault", S.FATAL, [W]),
    ("fatal", "controller_off", S.FATAL, []),
    ("fatal", "controller_degraded", S.FATAL, [W]),
    ("fatal", "controller_fault_then_recover", S.FATAL, [W, CA]),
    ("fatal", "controller_recovers", S.FATAL, []),
    ("fatal", "position_fault", S.FATAL, [W]),
    ("fatal", "radar_fault", S.FATAL, [W]),
    ("fatal", "radar_degraded", S.FATAL, [W]),
    ("fatal", "radar_silent", S.FATAL, [W]),
    ("fatal", "new_sensor", S.FATAL, []),
    ("fatal", "new_controller", S.FATAL, []),
    ("fatal", "new_controller_faulty", S.FATAL, [W]),
    ("fatal", "time_passes", S.FATAL, []),
]


@pytest.mark.parametrize("state,event,after,alerts", CASES, ids=[f"{s}-{e}" for s, e, *_ in CASES])
def test_state_event(state: str, event: str, after: ImState, alerts: list) -> None:
    m, t = STATES[state]()
    raised = EVENTS[event](m, t)
    assert m.state is after
    assert [a.type for a in raised] == alerts, raised


def test_every_state_and_event_has_a_case() -> None:
    covered = {(s, e) for s, e, *_ in CASES}
    missing = {(s, e) for s in STATES for e in EVENTS} - covered
    # A controller cannot fall silent in NOT_READY or FATAL: there is none.
    assert missing == {("not_ready", "controller_silent"), ("fatal", "controller_silent")}


# ------------------------------------------------------------------ details
def test_wait_restarts_when_a_new_driver_appears() -> None:
    m, _ = waiting()
    keepalive(m, 8.0)
    report(m, L, OK, 8.0)
    keepalive(m, 9.9)
    assert m.tick(WAIT) == [] and m.state is ImState.WAITING
    keepalive(m, 17.9)
    assert [a.type for a in m.tick(18.0)] == [AlertType.DRIVERS_READY]


def test_driver_that_never_reports_is_named_in_not_ready() -> None:
    m = InterfaceMonitor(2.0, expected_drivers=[C, G])
    m.start(0.0)
    report(m, G, OK, 0.0)
    alerts = m.tick(2.0)
    assert [a.type for a in alerts] == [AlertType.NOT_READY]
    text = alerts[0].description
    assert "lon_controller (no driver reported it)" in text and f"never reported: {C}" in text


def test_driver_failing_post_is_warned_and_blocks_readiness() -> None:
    m = InterfaceMonitor(2.0)
    m.start(0.0)
    report(m, G, OK, 0.0)
    first = report(m, C, FAULT, 0.5, "POST failed: no data on 'truth' within 3 s")
    assert [a.type for a in first] == [AlertType.WARNING] and "POST failed" in first[0].description
    keepalive(m, 2.4)
    alerts = m.tick(2.5)
    assert [a.type for a in alerts] == [AlertType.NOT_READY]
    assert f"{C} FAULT: POST failed" in alerts[0].description


def test_post_in_progress_then_operational_raises_nothing() -> None:
    m = InterfaceMonitor(2.0)
    m.start(0.0)
    assert report(m, C, OFF, 0.0, "POST running") == []
    assert report(m, C, OK, 0.3) == []


def test_redundant_controller_loss_is_a_warning_then_capability_lost() -> None:
    m = InterfaceMonitor(1.0)
    m.start(0.0)
    for name in (C, C2, G):
        report(m, name, OK, 0.0)
    m.tick(1.0)
    first = report(m, C, FAULT, 1.5)
    assert [a.type for a in first] == [AlertType.WARNING] and m.state is ImState.DRIVERS_READY
    assert m.capability_health("lon_controller") is CapabilityHealth.DEGRADED
    second = report(m, C2, FAULT, 1.6)
    assert [a.type for a in second] == [AlertType.WARNING] and m.state is ImState.CAPABILITY_LOST
    assert "critical capability 'lon_controller' lost" in second[0].description
    assert [a.type for a in report(m, C2, OK, 2.0)] == [AlertType.CAUTION, AlertType.DRIVERS_READY]


def test_degraded_not_accepted_when_table_says_so() -> None:
    table = parse_capability_table({"position": {"accept_degraded": False}})
    m = InterfaceMonitor(1.0, table)
    m.start(0.0)
    report(m, C, OK, 0.0)
    report(m, G, DEG, 0.0)
    assert [a.type for a in m.tick(1.0)] == [AlertType.NOT_READY]


def test_non_critical_capability_can_be_made_critical() -> None:
    table = parse_capability_table({"sensor": {"critical": True}})
    m = InterfaceMonitor(1.0, table)
    m.start(0.0)
    report(m, C, OK, 0.0)
    report(m, G, OK, 0.0)
    alerts = m.tick(1.0)
    assert [a.type for a in alerts] == [AlertType.NOT_READY] and "sensor" in alerts[0].description


def test_faster_status_rate_means_faster_silence_detection() -> None:
    table = parse_capability_table({"lon_controller": {"expected_status_rate_hz": 10.0}})
    m = InterfaceMonitor(0.0, table)
    m.start(0.0)
    report(m, C, OK, 0.0)
    report(m, G, OK, 0.0)
    m.tick(0.0)
    report(m, G, OK, 0.3)
    alerts = m.tick(0.31)
    assert [a.type for a in alerts] == [AlertType.WARNING] and "silent" in alerts[0].description


def test_drivers_with_capability_lists_usable_ones_operational_first() -> None:
    m = InterfaceMonitor(1.0)
    m.start(0.0)
    report(m, R, DEG, 0.0)
    report(m, L, OK, 0.0)
    assert [r.name for r in m.drivers_with_capability("sensor")] == [L, R]
    report(m, L, FAULT, 0.5)
    assert [r.name for r in m.drivers_with_capability("sensor")] == [R]
    assert m.drivers_with_capability("lightbar") == []


@pytest.mark.parametrize("statuses,expected", [
    ((OK,), CapabilityHealth.AVAILABLE),
    ((DEG,), CapabilityHealth.DEGRADED),
    ((OK, FAULT), CapabilityHealth.DEGRADED),
    ((FAULT,), CapabilityHealth.UNAVAILABLE),
    ((OFF, FAULT), CapabilityHealth.UNAVAILABLE),
    ((), CapabilityHealth.UNAVAILABLE),
])
def test_capability_health(statuses: tuple[int, ...], expected: CapabilityHealth) -> None:
    m = InterfaceMonitor(1.0)
    m.start(0.0)
    for name, value in zip((R, L), statuses):
        report(m, name, value, 0.0)
    assert m.capability_health("sensor") is expected


@pytest.mark.parametrize("state,alert", [("waiting", None), ("ready", AlertType.DRIVERS_READY),
                                         ("not_ready", AlertType.NOT_READY), ("lost", None),
                                         ("fatal", AlertType.FATAL)])
def test_state_alert(state: str, alert) -> None:
    m, _ = STATES[state]()
    got = m.state_alert()
    assert (got.type if got else None) == alert


def test_unknown_capability_is_non_critical() -> None:
    m = InterfaceMonitor(1.0)
    m.start(0.0)
    m.on_status("/veh1/drivers/cam", OK, ["camera"], [], "", 0.0)
    assert "camera" not in m.critical_capabilities
    assert m.driver("/veh1/drivers/cam").silence_timeout_s == 3.0


@pytest.mark.parametrize("value", [-1.0, float("nan"), "2"])
def test_bad_wait_time(value) -> None:
    with pytest.raises(InterfaceManagerConfigError, match="driver_wait_time_s"):
        InterfaceMonitor(value)


@pytest.mark.parametrize("raw,match", [
    ({"sensor": {"critcal": True}}, "unknown key"),
    ({"sensor": {"critical": "yes"}}, "true/false"),
    ({"sensor": {"expected_status_rate_hz": 0}}, "expected_status_rate_hz"),
    ({"sensor": 3}, "expected a mapping"),
])
def test_bad_capability_table(raw, match: str) -> None:
    with pytest.raises(InterfaceManagerConfigError, match=match):
        parse_capability_table(raw)


def test_default_table_critical_capabilities() -> None:
    assert InterfaceMonitor(1.0).critical_capabilities == ["lon_controller", "position"]


def test_gnss_gap_is_a_state_not_a_latch() -> None:
    m, t = ready()
    alerts = report(m, G, FAULT, t, "no data on 'truth' for 0.6 s")
    assert [a.type for a in alerts] == [AlertType.WARNING] and m.state is ImState.CAPABILITY_LOST
    assert "critical capability 'position' lost: /veh1/drivers/gnss FAULT: no data" in alerts[0].description
    assert m.state_alert() is None        # not re-announced: SystemCapability repeats it
    back = report(m, G, OK, t + 0.2)
    assert [a.type for a in back] == [AlertType.CAUTION, AlertType.DRIVERS_READY]
    assert m.state is ImState.DRIVERS_READY


def test_give_up_names_what_never_came() -> None:
    m = InterfaceMonitor(1.0, give_up_after_s=5.0)
    m.start(0.0)
    report(m, G, OK, 0.0)
    assert [a.type for a in m.tick(1.0)] == [AlertType.NOT_READY]
    report(m, G, OK, 3.0)
    assert m.tick(5.9) == []
    alerts = m.tick(6.0)
    assert [a.type for a in alerts] == [AlertType.FATAL]
    assert "gave up 5 s after the driver wait" in alerts[0].description and "lon_controller" in alerts[0].description


def test_give_up_zero_waits_for_ever() -> None:
    m = InterfaceMonitor(1.0, give_up_after_s=0.0)
    m.start(0.0)
    m.tick(1.0)
    assert m.tick(1000.0) == [] and m.state is ImState.NOT_READY
    report(m, C, OK, 1000.5)
    report(m, G, OK, 1000.5)
    assert m.state is ImState.DRIVERS_READY


@pytest.mark.parametrize("value", [-1.0, float("nan"), True])
def test_bad_give_up(value) -> None:
    with pytest.raises(InterfaceManagerConfigError, match="give_up_after_s"):
        InterfaceMonitor(1.0, give_up_after_s=value)

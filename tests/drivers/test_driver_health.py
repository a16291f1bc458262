"""HealthMonitor: POST sequencing and status derived from declared stream freshness."""

from __future__ import annotations

import pytest

from carma.drivers.errors import DriverConfigError
from carma.drivers.health import DriverState, HealthMonitor, PostPhase, StreamSpec

GNSS = StreamSpec("fix", expected_rate_hz=10.0)               # stale after 0.5 s
AUX = StreamSpec("aux", expected_rate_hz=10.0, required=False)


def feed(monitor: HealthMonitor, stream: str, start: float, stop: float, period: float) -> None:
    t = start
    while t <= stop + 1e-9:
        monitor.record(stream, t)
        t += period


def started(streams=(GNSS,), timeout=2.0, ok=True) -> HealthMonitor:
    m = HealthMonitor(streams, post_timeout_s=timeout)
    m.start_post(0.0)
    m.device_check(ok, "probe ok" if ok else "port closed")
    return m


def test_off_before_post_starts() -> None:
    m = HealthMonitor((GNSS,), post_timeout_s=1.0)
    assert m.evaluate(0.0).state is DriverState.OFF
    assert m.evaluate(0.0).post is PostPhase.NOT_STARTED


def test_off_while_post_waits_for_data() -> None:
    m = started()
    report = m.evaluate(1.0)
    assert (report.state, report.post) == (DriverState.OFF, PostPhase.RUNNING)


def test_post_passes_on_first_data() -> None:
    m = started()
    m.record("fix", 0.3)
    report = m.evaluate(0.35)
    assert (report.state, report.post) == (DriverState.OPERATIONAL, PostPhase.PASSED)
    assert report.message.startswith("POST passed")


def test_post_fails_when_required_stream_never_arrives() -> None:
    m = started(timeout=2.0)
    report = m.evaluate(2.0)
    assert (report.state, report.post) == (DriverState.FAULT, PostPhase.FAILED)
    assert "no data on 'fix' within 2 s" in report.message


def test_post_fails_when_device_check_fails() -> None:
    m = started(ok=False)
    m.record("fix", 0.1)
    report = m.evaluate(0.2)
    assert (report.state, report.post) == (DriverState.FAULT, PostPhase.FAILED)
    assert "device check failed: port closed" in report.message


def test_failed_device_probe_stays_fault_even_with_data() -> None:
    m = started(ok=False)
    feed(m, "fix", 0.0, 5.0, 0.1)
    assert m.evaluate(5.0).state is DriverState.FAULT


def test_post_without_streams_passes_on_device_check() -> None:
    m = started(streams=())
    assert m.evaluate(0.0).state is DriverState.OPERATIONAL


def test_post_times_out_without_device_check() -> None:
    m = HealthMonitor((), post_timeout_s=1.0)
    m.start_post(0.0)
    report = m.evaluate(1.0)
    assert report.state is DriverState.FAULT and "did not finish" in report.message


def test_stale_required_stream_is_fault() -> None:
    m = started()
    feed(m, "fix", 0.0, 2.0, 0.1)
    assert m.evaluate(2.0).state is DriverState.OPERATIONAL
    report = m.evaluate(2.6)
    assert report.state is DriverState.FAULT and "no data on 'fix' for 0.6 s" in report.message


def test_stream_recovers_after_staleness() -> None:
    m = started()
    feed(m, "fix", 0.0, 2.0, 0.1)
    assert m.evaluate(3.0).state is DriverState.FAULT
    feed(m, "fix", 3.0, 3.2, 0.1)
    assert m.evaluate(3.2).state is DriverState.OPERATIONAL


def test_late_device_recovers_after_failed_post() -> None:
    m = started(timeout=1.0)
    assert m.evaluate(1.0).state is DriverState.FAULT
    m.record("fix", 4.0)
    report = m.evaluate(4.0)
    assert report.state is DriverState.OPERATIONAL and report.post is PostPhase.FAILED
    assert "recovered" in report.message


def test_stale_optional_stream_is_degraded() -> None:
    m = started(streams=(GNSS, AUX))
    feed(m, "fix", 0.0, 3.0, 0.1)
    feed(m, "aux", 0.0, 1.0, 0.1)
    report = m.evaluate(3.0)
    assert report.state is DriverState.DEGRADED and "'aux'" in report.message


def test_slow_stream_is_degraded() -> None:
    m = started()
    feed(m, "fix", 0.0, 4.0, 0.4)  # 2.5 Hz against 10 Hz declared, never older than 0.5 s
    report = m.evaluate(4.0)
    assert report.state is DriverState.DEGRADED and "Hz" in report.message


def test_rate_not_judged_before_a_full_window() -> None:
    m = started()
    feed(m, "fix", 0.0, 0.4, 0.4)
    assert m.evaluate(0.4).state is DriverState.OPERATIONAL


@pytest.mark.parametrize("source_a,source_b,clear,expected", [
    ("device", "device", "device", DriverState.OPERATIONAL),
    ("device", "io", "device", DriverState.FAULT),
    ("device", "io", "io", DriverState.FAULT),
])
def test_faults_are_kept_per_source(source_a, source_b, clear, expected) -> None:
    m = started(streams=())
    m.set_fault("a", source_a)
    m.set_fault("b", source_b)
    m.set_fault(None, clear)
    assert m.evaluate(0.0).state is expected


def test_reported_degradation() -> None:
    m = started(streams=())
    m.set_degraded("float RTK lost")
    report = m.evaluate(0.0)
    assert report.state is DriverState.DEGRADED and "float RTK lost" in report.message


def test_device_off_wins() -> None:
    m = started(streams=())
    m.set_fault("x")
    m.set_off("ignition off")
    assert m.evaluate(0.0).state is DriverState.OFF


def test_unknown_stream_is_rejected() -> None:
    m = started()
    with pytest.raises(DriverConfigError, match="unknown stream 'gps'"):
        m.record("gps", 0.0)


@pytest.mark.parametrize("kwargs,match", [
    ({"name": "", "expected_rate_hz": 1.0}, "name"),
    ({"name": "x", "expected_rate_hz": 0.0}, "expected_rate_hz"),
    ({"name": "x", "expected_rate_hz": 1.0, "min_rate_fraction": 1.5}, "min_rate_fraction"),
])
def test_bad_stream_spec(kwargs, match) -> None:
    with pytest.raises(DriverConfigError, match=match):
        StreamSpec(**kwargs)


def test_duplicate_stream_names_rejected() -> None:
    with pytest.raises(DriverConfigError, match="unique"):
        HealthMonitor((GNSS, GNSS), post_timeout_s=1.0)


def test_driver_state_values_match_driver_status() -> None:
    from carma.msgs import carma_msgs

    s = carma_msgs.DriverStatus
    assert [DriverState.OFF, DriverState.OPERATIONAL, DriverState.DEGRADED, DriverState.FAULT] == \
        [s.OFF, s.OPERATIONAL, s.DEGRADED, s.FAULT]


def test_healthy_evaluation_equals_the_full_derivation() -> None:
    m = started((GNSS, AUX))
    feed(m, "fix", 0.0, 2.0, 0.1)
    feed(m, "aux", 0.0, 2.0, 0.1)
    report = m.evaluate(2.0)
    assert (report.state, report.message, report.post) == (DriverState.OPERATIONAL, "POST passed; device healthy",
                                                           PostPhase.PASSED)
    # a slow stream, a stale one, a fault: the fast path steps aside and the texts are built
    assert m.evaluate(2.45).state is DriverState.OPERATIONAL
    assert m.evaluate(2.6).state is DriverState.FAULT and "no data on 'fix'" in m.evaluate(2.6).message
    m.set_fault("overheat")
    feed(m, "fix", 2.7, 3.0, 0.1)
    assert m.evaluate(3.0).state is DriverState.FAULT
    m.set_fault(None)
    assert m.evaluate(3.0).state is DriverState.DEGRADED  # aux is stale (optional): degraded

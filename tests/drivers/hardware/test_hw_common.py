"""Shared hardware-driver pieces: the bad-input counter, DBC paths and signal maps."""

from __future__ import annotations

import pytest

from carma.drivers.errors import DriverConfigError
from carma.drivers.hardware.common import DbcSignalMap, InputErrorCounter, SignalRef, load_dbc, resolve_config_path


def test_counter_logs_each_kind_once_per_interval_with_the_count_since() -> None:
    lines: list[str] = []
    c = InputErrorCounter("bus", lines.append, log_interval_s=2.0)
    for k in range(100):
        c.count("bad_dlc_frames", f"frame {k}", now=k * 0.01)   # 1 s of garbage
    c.count("unknown_frames", "id 0x7AB", now=0.5)
    assert c.totals == {"bad_dlc_frames": 100, "unknown_frames": 1} and c.total == 101
    assert lines == ["bus: 1 bad dlc frames, dropped (latest: frame 0)",
                     "bus: 1 unknown frames, dropped (latest: id 0x7AB)"]
    c.count("bad_dlc_frames", "frame 100", now=2.5)
    assert lines[-1] == "bus: 100 bad dlc frames in the last 2.5 s, dropped (latest: frame 100)"
    assert c.last_seen_s() == 2.5 and c.last_seen_s(["unknown_frames"]) == 0.5
    with pytest.raises(DriverConfigError, match="log_interval_s"):
        InputErrorCounter("bus", lines.append, log_interval_s=0.0)


def test_paths_and_maps_fail_with_the_key() -> None:
    assert resolve_config_path("carma_demo_sedan/powertrain.dbc", "x").is_file()
    with pytest.raises(DriverConfigError, match="dbc_path: file 'nope.dbc' not found"):
        resolve_config_path("nope.dbc", "dbc_path")
    db = load_dbc("carma_demo_sedan/powertrain.dbc", "x")
    assert load_dbc("carma_demo_sedan/powertrain.dbc", "x") is db  # parsed once
    m = DbcSignalMap(db, {"speed": SignalRef("VEHICLE_SPEED", "WheelSpeed", scale=1 / 3.6), "none": None},
                     "driver can", "signals")
    assert list(m.refs) == ["speed"] and m.refs["speed"].value({"WheelSpeed": 36.0}) == pytest.approx(10.0)
    with pytest.raises(DriverConfigError, match="driver can: key 'signals.speed.message': no message 'NOPE'"):
        DbcSignalMap(db, {"speed": SignalRef("NOPE", "WheelSpeed")}, "driver can", "signals")
    with pytest.raises(ValueError, match="scale"):
        SignalRef("VEHICLE_SPEED", "WheelSpeed", scale=0.0)
    assert SignalRef("A", "B", true_values=[2]).flag({"B": 2}) and not SignalRef("A", "B", true_values=[2]).flag({"B": 1})

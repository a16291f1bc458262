"""OEM vehicle CAN bus driver on python-can, with the signal map from a DBC file (cantools).

:class:`CanDeviceDriver` is what every CAN driver here shares (the vehicle bus, the J1939
reader, the radar, the controller, the lights): it opens any python-can interface by
configuration, reads every waiting frame on a poll timer (``recv(timeout=0)``, bounded per
poll), looks the frame up in the DBC, decodes it with cantools and hands the physical
values to the subclass.  A frame whose id is not in the DBC, whose DLC differs from the
DBC's length, that does not decode, or that is a bus error frame is counted by kind and
dropped; each kind is logged at most once per ``log_interval_s``
(:class:`~carma.drivers.hardware.common.InputErrorCounter`).  Each DBC message the driver
uses is a health stream at its DBC cycle time (or ``message_rates_hz``), so a message that
stops arriving is reported by name.

:class:`HardwareCanDriver` (registry ``hw_can``) publishes ``carma_msgs/CanVehicleData`` on
``/<vehicle>/drivers/can/vehicle_data``, exactly as ``sim_can`` does: which DBC message and
signal is the wheel speed, acceleration, yaw rate, brake and throttle position, ACC switch
and driver override is configuration (``signals``), and the quantities stay in the bus's
units (``wheel_speed_unit`` ...), which sensor fusion normalises.  A message is published
each time the frame carrying the wheel speed arrives, with the latest value of every other
signal; the yaw rate is valid only while its frame is fresh.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any

from carma.drivers.base import Driver, DriverParams
from carma.drivers.errors import DeviceError, DriverConfigError
from carma.drivers.hardware.common import (CanBusConfig, DbcSignalMap, InputErrorCounter, SignalRef, expected_rate_hz,
                                           load_dbc, open_can_bus)
from carma.drivers.health import StreamSpec
from carma.drivers.units import ACCEL_UNITS, SPEED_UNITS
from carma.msgs import carma_msgs, header

__all__ = ["CanDeviceParams", "CanDeviceDriver", "CanVehicleSignals", "HardwareCanParams", "HardwareCanDriver",
           "YAW_RATE_UNITS"]

#: Value of 1 rad/s in each yaw-rate unit (as sim_can).
YAW_RATE_UNITS: dict[str, float] = {"rad/s": 1.0, "deg/s": 180.0 / math.pi}


@dataclass
class CanDeviceParams(DriverParams):
    """Parameters of every CAN driver."""

    bus: CanBusConfig = field(default_factory=CanBusConfig)
    dbc_path: str = field(default="", metadata={
        "help": "DBC file: absolute, relative to carma/data/vehicles, or to the working directory"})
    dbc_strict: bool = field(default=True, metadata={
        "help": "refuse DBC files with overlapping signals (false for OEM files that have them)"})
    message_rates_hz: dict[str, float] = field(default_factory=dict, metadata={
        "help": "expected rate per DBC message name, where the DBC has no GenMsgCycleTime"})
    poll_period_s: float = field(default=0.005, metadata={"min": 0.0005, "max": 0.1, "unit": "s"})
    max_frames_per_poll: int = field(default=2000, metadata={
        "min": 1, "help": "frames read per poll at most (a flooded bus cannot starve the executor)"})
    log_interval_s: float = field(default=5.0, metadata={
        "min": 0.1, "unit": "s", "help": "each kind of bad frame is logged at most once per interval"})


class CanDeviceDriver(Driver, abc.ABC):
    """A driver whose device is a CAN bus described by a DBC file (abstract).

    Subclasses build their signal map in :meth:`configure_signals` (returning the DBC
    messages they decode, each with whether it is a required stream) and receive decoded
    frames in :meth:`on_frame`."""

    Params = CanDeviceParams

    # ------------------------------------------------------------ subclass API
    @abc.abstractmethod
    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        """Check the configured map against ``db``; return (DBC message, required) pairs."""

    @abc.abstractmethod
    def on_frame(self, message: Any, decoded: dict[str, Any], now: float) -> None:
        """A frame of one of the configured messages arrived and decoded."""

    def lookup(self, arbitration_id: int, is_extended: bool) -> Any:
        """The configured DBC message for a frame id, ``UNUSED`` for a DBC message the driver
        does not use, or None for an id the DBC does not know."""
        key = (arbitration_id, is_extended)
        message = self._by_id.get(key)
        if message is not None:
            return message
        return UNUSED if key in self._dbc_ids else None

    @property
    def bus(self) -> Any:
        """The open python-can bus (None before POST or after shutdown)."""
        return self._bus

    def send_frame(self, message: Any, values: dict[str, Any]) -> bool:
        """Encode ``values`` with the DBC message and send it: True when it went on the bus,
        False without one (not open); DeviceError if the bus refuses."""
        import can

        if self._bus is None:
            return False
        data = message.encode(values, strict=True)
        frame = can.Message(arbitration_id=message.frame_id, is_extended_id=message.is_extended_frame,
                            data=data, is_fd=bool(getattr(message, "is_fd", False)))
        try:
            self._bus.send(frame, timeout=0.0)
        except (can.CanError, OSError) as exc:
            raise DeviceError(f"CAN send of {message.name} on {self.params.bus.describe()} failed: {exc}") from exc
        self.frames_sent += 1
        return True

    # ------------------------------------------------------------ driver hooks
    def declared_streams(self) -> tuple[StreamSpec, ...]:
        return tuple(self._streams)

    def on_configure(self) -> None:
        p = self.params
        self._bus: Any = None
        where = f"driver {self.name}"
        if not p.dbc_path:
            raise DriverConfigError(f"{where}: key 'dbc_path': a DBC file is required")
        self.db = load_dbc(p.dbc_path, f"{where}: key 'dbc_path'", p.dbc_strict)
        self.frames_read = 0
        self.frames_sent = 0
        self._dbc_ids = {(m.frame_id, m.is_extended_frame) for m in self.db.messages}
        used = self.configure_signals(self.db)
        self._by_id: dict[tuple[int, bool], Any] = {}
        self._streams: list[StreamSpec] = []
        self._stream_of: dict[str, str] = {}
        for message, required in used:
            self._by_id[(message.frame_id, message.is_extended_frame)] = message
            if required is None or message.name in self._stream_of:
                continue
            rate = expected_rate_hz(message, p.message_rates_hz, where)
            self._streams.append(StreamSpec(message.name, rate, required=required))
            self._stream_of[message.name] = message.name
        super().on_configure()

    def setup_device(self) -> None:
        self.errors = InputErrorCounter(f"CAN {self.params.bus.describe()}", self.log.warn,
                                        self.params.log_interval_s)
        guarded = self._guarded(lambda _msg: self._poll(), f"CAN {self.params.bus.describe()}")
        self.create_timer(self.params.poll_period_s, lambda: guarded(None))

    def post_device(self) -> str:
        if self._bus is None:
            self._bus = open_can_bus(self.params.bus)
        return f"CAN bus {self.params.bus.describe()} open, DBC {self.params.dbc_path}"

    def teardown_device(self) -> None:
        bus, self._bus = self._bus, None
        if bus is not None:
            bus.shutdown()

    # -------------------------------------------------------------- internals
    def _poll(self) -> None:
        bus = self._bus
        if bus is None:
            return
        import can

        now = self.now()
        errors = self.errors
        for _ in range(self.params.max_frames_per_poll):
            try:
                frame = bus.recv(timeout=0.0)
            except (can.CanError, OSError, ValueError) as exc:
                raise DeviceError(f"CAN receive on {self.params.bus.describe()} failed: {exc}") from exc
            if frame is None:
                return
            self.frames_read += 1
            if frame.is_error_frame:
                errors.count("error_frames", f"error frame id 0x{frame.arbitration_id:X}", now)
                continue
            if frame.is_remote_frame:
                continue
            message = self.lookup(frame.arbitration_id, frame.is_extended_id)
            if message is None:
                errors.count("unknown_frames", f"id 0x{frame.arbitration_id:X} is not in the DBC", now)
                continue
            if message is UNUSED:
                continue
            if frame.dlc != message.length:
                errors.count("bad_dlc_frames", f"{message.name} (0x{frame.arbitration_id:X}) DLC {frame.dlc}, "
                             f"the DBC says {message.length}", now)
                continue
            try:
                decoded = message.decode(bytes(frame.data), decode_choices=False)
            except Exception as exc:  # noqa: BLE001 - cantools raises several kinds for bad data
                errors.count("undecodable_frames", f"{message.name}: {exc}", now)
                continue
            stream = self._stream_of.get(message.name)
            if stream is not None:
                self.device_data(stream)
            self.on_frame(message, decoded, now)


#: Marker returned by :meth:`CanDeviceDriver.lookup` for a DBC message the driver ignores.
UNUSED = object()


@dataclass
class CanVehicleSignals:
    """Which DBC message and signal carries each quantity (``null``: the bus has none)."""

    wheel_speed: SignalRef
    accel: SignalRef | None = None
    yaw_rate: SignalRef | None = None
    brake_position: SignalRef | None = None
    throttle_position: SignalRef | None = None
    acc_switch_on: SignalRef | None = None
    driver_override: SignalRef | None = None


@dataclass
class HardwareCanParams(CanDeviceParams):
    signals: CanVehicleSignals | None = None
    wheel_speed_unit: str = field(default="km/h", metadata={"choices": tuple(SPEED_UNITS)})
    wheel_speed_sigma: float = field(default=0.0, metadata={
        "min": 0.0, "help": "sensor noise, in wheel_speed_unit (the variance adds the signal resolution's)"})
    accel_unit: str = field(default="m/s^2", metadata={"choices": tuple(ACCEL_UNITS)})
    yaw_rate_unit: str = field(default="deg/s", metadata={"choices": tuple(YAW_RATE_UNITS)})
    yaw_rate_sign: float = field(default=1.0, metadata={
        "choices": (1.0, -1.0), "help": "-1 when the bus counts clockwise positive"})
    signal_timeout_s: float = field(default=0.5, metadata={
        "min": 0.01, "unit": "s", "help": "a flag or value older than this is not valid"})
    data_topic: str = "can/vehicle_data"


class HardwareCanDriver(CanDeviceDriver):
    """OEM vehicle bus (capability ``can``) decoded through a DBC signal map."""

    Params = HardwareCanParams
    capabilities = ("can",)

    def configure_signals(self, db: Any) -> list[tuple[Any, bool]]:
        p = self.params
        if p.signals is None:
            raise DriverConfigError(f"driver {self.name}: key 'signals': a signal map is required "
                                    f"(at least wheel_speed)")
        refs = {name: getattr(p.signals, name) for name in CanVehicleSignals.__dataclass_fields__}
        self._map = DbcSignalMap(db, refs, f"driver {self.name}", "signals")
        self._values: dict[str, float] = {}
        self._flags: dict[str, bool] = {}
        self._value_s: dict[str, float] = {}
        self._trigger = p.signals.wheel_speed.message
        self._by_message = self._map.by_message()
        speed_signal = db.get_message_by_name(self._trigger).get_signal_by_name(p.signals.wheel_speed.signal)
        resolution = abs(float(speed_signal.scale) * p.signals.wheel_speed.scale)
        self._speed_variance = p.wheel_speed_sigma**2 + resolution**2 / 12.0
        return [(message, name == self._trigger) for name, message in self._map.messages.items()]

    def setup_device(self) -> None:
        super().setup_device()
        self._pub = self.create_api_publisher(carma_msgs.CanVehicleData, self.params.data_topic)

    def on_frame(self, message: Any, decoded: dict[str, Any], now: float) -> None:
        for quantity, ref in self._by_message.get(message.name, ()):
            if quantity in ("acc_switch_on", "driver_override"):
                self._flags[quantity] = ref.flag(decoded)
            else:
                self._values[quantity] = ref.value(decoded)
            self._value_s[quantity] = now
        if message.name == self._trigger:
            self._publish(now)

    def _fresh(self, quantity: str, now: float) -> bool:
        t = self._value_s.get(quantity)
        return t is not None and now - t <= self.params.signal_timeout_s

    def _publish(self, now: float) -> None:
        p = self.params
        v = self._values
        yaw_valid = "yaw_rate" in v and self._fresh("yaw_rate", now)
        self._pub.publish(carma_msgs.CanVehicleData(
            header=header(now, "base_link"),
            wheel_speed=max(0.0, v["wheel_speed"]), wheel_speed_unit=p.wheel_speed_unit,
            wheel_speed_variance=self._speed_variance,
            accel=v.get("accel", 0.0), accel_unit=p.accel_unit,
            yaw_rate=p.yaw_rate_sign * v.get("yaw_rate", 0.0) if yaw_valid else 0.0,
            yaw_rate_unit=p.yaw_rate_unit, yaw_rate_valid=yaw_valid,
            brake_position=min(1.0, max(0.0, v.get("brake_position", 0.0))),
            throttle_position=min(1.0, max(0.0, v.get("throttle_position", 0.0))),
            acc_switch_on=self._flags.get("acc_switch_on", False) and self._fresh("acc_switch_on", now),
            # an override flag that stopped arriving is kept: dropping it could hand control back
            driver_override=self._flags.get("driver_override", False),
        ))

"""CooperativeMerge: the vehicle side of the RSU ramp meter, every path.

A host on a hand-made ramp route (lane 0 ends at 700 m), a real MobilityRouter whose
outbox the test reads, and RSU messages built as the RSU builds them: accept (INFO ->
MERGE -> ACK -> COMMANDs -> the complex maneuver follows them -> lane change at the merge
point -> merged), NACK, no answer, stale commands, and no gap (the lane change never
starts), each ending in the fallback where the plug-in plans nothing.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from carma.environment.geometry import geodetic_to_ecef
from carma.guidance.conflict_detector import ConflictDetector
from carma.guidance.mobility_router import (
    CarmaMobilityMessages,
    MobilityOutbox,
    MobilityRouter,
    MobilityRouterConfig,
)
from carma.guidance.plugins import (
    Dimension,
    LaneChange,
    ManeuverInputs,
    PiecewiseRoute,
    PluginError,
    Trajectory,
    VehicleState,
)
from carma.msgs import cooperative_merge as rsu_protocol
from carma.msgs import carma_msgs, std_msgs
from carma.plugins.cooperative_merge import (
    CooperativeMergePlugin,
    MergeState,
    RampMeterManeuver,
)
from tests.plugins.fakes import Clock, services

METER_LAT, METER_LON = 38.94, -77.165
METER_M = 250.0
RSU = "rsu_ramp"


class RampRoute(PiecewiseRoute):
    """Lane 0 (the ramp, then the acceleration lane) ends at 700 m; the meter is at 250 m."""

    def __init__(self) -> None:
        super().__init__(2000.0, ((0.0, 20.0), (400.0, 29.0)), ((0.0, 1, None), (400.0, 3, 1), (700.0, 2, 0)),
                         reference_lane=0, lane_ends={0: 700.0})

    def locate_ecef(self, x_m: float, y_m: float, z_m: float):
        mx, my, mz = geodetic_to_ecef(METER_LAT, METER_LON, 0.0)
        if math.dist((x_m, y_m, z_m), (float(mx), float(my), float(mz))) < 0.1:
            return METER_M, -4.0
        return None


class Host:
    def __init__(self, downtrack_m: float = 120.0, speed_mps: float = 15.0, lane: int = 0, **params) -> None:
        self.clock = Clock(10.0)
        self.state = VehicleState(valid=True, downtrack_m=downtrack_m, speed_mps=speed_mps, lane_index=lane,
                                  now_s=self.clock.t)
        self.requests: list = []
        self.responses: list = []
        self.operations: list = []
        self.replans: list[str] = []
        self.router = MobilityRouter(MobilityRouterConfig(host_static_id="veh1", host_bsm_id="0000ABCD"),
                                     MobilityOutbox(self.requests.append, self.responses.append, lambda _m: None,
                                                    self.operations.append),
                                     CarmaMobilityMessages(), ConflictDetector())
        svc = services("CooperativeMerge", route=RampRoute(), clock=self.clock, mobility_router=self.router,
                       replan_requester=self.replans.append, params=params)
        svc.vehicle_state_provider = lambda: self.state
        self.plugin = CooperativeMergePlugin(svc)
        self.plugin.initialize()

    def move(self, dt_s: float, **changes) -> None:
        self.clock.t += dt_s
        self.state = dataclasses.replace(self.state, now_s=self.clock.t, **changes)

    def loop(self, dt_s: float = 0.1, **changes) -> None:
        self.move(dt_s, **changes)
        self.plugin.loop()

    def header(self, plan_id: str = "00000000-0000-0000-0000-00000000info", recipient: str = "UNSET"):
        return carma_msgs.MobilityHeader(header=std_msgs.Header(), sender_id=RSU, recipient_id=recipient,
                                         sender_bsm_id="00000000", plan_id=plan_id,
                                         timestamp_ms=int(self.clock.t * 1000))

    def info(self) -> None:
        x, y, z = geodetic_to_ecef(METER_LAT, METER_LON, 0.0)
        msg = carma_msgs.MobilityRequest(
            m_header=self.header(), strategy=rsu_protocol.STRATEGY,
            location=carma_msgs.MobilityLocation(ecef_x_m=float(x), ecef_y_m=float(y), ecef_z_m=float(z), known=True),
            strategy_params=rsu_protocol.format_info(5.0, 220.0, 230.0))
        self.router.handle_request(msg, self.clock.t)

    def answer(self, accepted: bool) -> None:
        req = self.requests[-1]
        self.router.handle_response(carma_msgs.MobilityResponse(
            m_header=self.header(req.m_header.plan_id, "veh1"), is_accepted=accepted, plan_type=req.plan_type,
            reason=1 if accepted else 5, repeat=1), self.clock.t)

    def command(self, speed_mps: float, accel_mps2: float = 1.5) -> None:
        self.router.handle_operation(carma_msgs.MobilityOperation(
            m_header=self.header(self.plugin.plan_id, "veh1"), strategy=rsu_protocol.STRATEGY,
            operation_params=rsu_protocol.format_command(speed_mps, accel_mps2, 0.0)), self.clock.t)

    def plan(self) -> Trajectory:
        trajectory = Trajectory(self.state.downtrack_m, self.state.downtrack_m + 300.0)
        self.plugin.plan_trajectory(trajectory, self.state.speed_mps)
        return trajectory

    def statuses(self) -> list[rsu_protocol.Status]:
        return [rsu_protocol.parse_status(op.operation_params) for op in self.operations
                if op.operation_params.startswith("STATUS|")]


def metered() -> Host:
    host = Host()
    host.info()
    host.answer(True)
    return host


def test_info_in_the_ramp_lane_sends_a_merge_request_to_the_rsu():
    host = Host(downtrack_m=120.0)
    host.info()
    assert host.plugin.state is MergeState.REQUESTED
    (req,) = host.requests
    assert req.m_header.recipient_id == RSU and req.strategy == "Carma/CooperativeMerge"
    merge = rsu_protocol.parse_merge(req.strategy_params)  # the RSU reads what the vehicle writes
    assert merge.dist_m == pytest.approx(130.0) and merge.lag_s == pytest.approx(1.3) and merge.max_accel_mps2 > 0
    assert host.plugin.meter.merge_m == pytest.approx(470.0) and host.plugin.meter.zone_end_m == pytest.approx(700.0)
    assert not host.responses  # the broadcast INFO itself is not answered


@pytest.mark.parametrize("downtrack, lane", [(50.0, 0), (120.0, 1), (260.0, 0)])
def test_no_request_outside_range_out_of_the_ramp_lane_or_past_the_meter(downtrack, lane):
    host = Host(downtrack_m=downtrack, lane=lane)
    host.info()
    assert host.plugin.state is MergeState.STANDBY and not host.requests


def test_an_unanswered_request_is_repeated_then_times_out_into_the_fallback():
    host = Host()
    host.info()
    for _ in range(6):
        host.loop()
    assert len(host.requests) >= 2 and len({r.m_header.plan_id for r in host.requests}) == 1
    for _ in range(30):
        host.loop()
        host.router.tick(host.clock.t)
    assert host.plugin.state is MergeState.FALLBACK and "no answer" in host.plugin.fallback_reason
    assert not host.plugin.available and host.plan().is_empty
    host.info()  # the same RSU is not asked again at once
    assert host.plugin.state is MergeState.FALLBACK


def test_nack_means_merging_on_its_own():
    host = Host()
    host.info()
    host.answer(False)
    assert host.plugin.state is MergeState.FALLBACK and "NACK" in host.plugin.fallback_reason
    host.loop()
    assert not host.plugin.available and "on its own" in host.plugin.unavailable_reason
    assert host.replans


def test_accepted_the_plugin_reports_status_and_follows_the_commands():
    host = metered()
    assert host.plugin.state is MergeState.COMMANDED
    host.command(8.0, 1.5)
    host.loop()
    assert host.plugin.available
    status = host.statuses()[-1]
    assert status.meter_dist_m == pytest.approx(130.0, abs=0.1) and status.lane == 0
    assert status.merge_dist_m == pytest.approx(350.0, abs=0.1) and status.speed_mps == pytest.approx(15.0)
    trajectory = host.plan()
    maneuver = trajectory.complex_maneuver
    assert isinstance(maneuver, RampMeterManeuver) and maneuver.end_dist_m == pytest.approx(470.0)
    cmd = maneuver.command_at(ManeuverInputs(120.0, 15.0, host.clock.t))
    assert cmd.speed_mps == pytest.approx(8.0) and cmd.max_accel_mps2 == pytest.approx(1.5)
    assert cmd.decel_limit_mps2 == pytest.approx(2.0)  # never less than the lane-end envelope's
    # the ramp's limit caps a faster command
    host.command(27.0, 2.0)
    assert maneuver.command_at(ManeuverInputs(300.0, 15.0, host.clock.t)).speed_mps == pytest.approx(20.0)


def test_the_lane_end_envelope_caps_the_command_near_the_end_of_the_acceleration_lane():
    host = metered()
    host.command(29.0, 2.0)
    maneuver = host.plan().complex_maneuver
    cmd = maneuver.command_at(ManeuverInputs(660.0, 25.0, host.clock.t))
    # 700 m end, 10 m margin, 2 m/s^2: sqrt(2 * 2 * 30)
    assert cmd.speed_mps == pytest.approx(math.sqrt(120.0), rel=1e-6)


def test_at_the_merge_point_it_plans_the_lane_change_then_reports_the_merge():
    host = metered()
    host.command(25.0, 2.0)
    host.loop(downtrack_m=469.0, speed_mps=25.0)
    assert host.plugin.state is MergeState.MERGING and any("merge point" in r for r in host.replans)
    trajectory = host.plan()
    (change,) = [m for m in trajectory.lateral if isinstance(m, LaneChange)]
    assert (change.from_lane, change.to_lane) == (0, 1) and change.start_dist_m == pytest.approx(469.0)
    # the longitudinal plan covers the change, from the entry speed toward the commanded 25 m/s
    assert trajectory.longitudinal[0].start_dist_m == pytest.approx(469.0)
    assert trajectory.longitudinal[-1].end_dist_m == pytest.approx(change.end_dist_m)
    assert not trajectory.free_spans(Dimension.LONGITUDINAL) or \
        trajectory.free_spans(Dimension.LONGITUDINAL)[0][0] >= change.end_dist_m - 1e-6
    host.command(25.0, 2.0)
    host.loop(downtrack_m=520.0, crosstrack_m=2.0)
    host.command(25.0, 2.0)
    host.loop(downtrack_m=540.0, lane_index=1, crosstrack_m=3.7)
    assert host.plugin.state is MergeState.MERGED and host.statuses()[-1].lane == 1
    assert not host.plugin.available and host.plan().is_empty
    sent = len(host.statuses())
    for _ in range(15):  # a second more of STATUS, so the RSU hears the merge, then silence
        host.loop(downtrack_m=host.state.downtrack_m + 2.5)
    assert 9 <= len(host.statuses()) - sent <= 10 and all(st.lane == 1 for st in host.statuses()[sent:])


def test_stale_commands_fall_back():
    host = metered()
    host.command(10.0)
    for _ in range(9):
        host.loop()
    assert host.plugin.state is MergeState.COMMANDED
    for _ in range(3):
        host.loop()
    assert host.plugin.state is MergeState.FALLBACK and "no COMMAND" in host.plugin.fallback_reason
    assert host.plan().is_empty


def test_no_gap_the_lane_change_does_not_start_and_the_plugin_falls_back():
    host = metered()
    host.command(25.0)
    host.loop(downtrack_m=470.0, speed_mps=25.0)
    assert host.plugin.state is MergeState.MERGING
    for _ in range(41):  # the driver never finds the gap: no lateral motion for 4 s
        host.command(25.0)
        host.loop(downtrack_m=host.state.downtrack_m + 2.5)
    assert host.plugin.state is MergeState.FALLBACK and "did not start" in host.plugin.fallback_reason
    host.loop(lane_index=1)  # RouteFollowing and LaneChange then merge it on their own
    assert host.plugin.state is MergeState.MERGED


def test_commands_from_another_sender_or_session_are_ignored():
    host = metered()
    host.router.handle_operation(carma_msgs.MobilityOperation(
        m_header=dataclasses.replace(host.header(host.plugin.plan_id, "veh1"), sender_id="rsu_other"),
        strategy=rsu_protocol.STRATEGY, operation_params=rsu_protocol.format_command(3.0, 1.0, 0.0)), host.clock.t)
    host.router.handle_operation(carma_msgs.MobilityOperation(
        m_header=host.header("11111111-0000-0000-0000-000000000000", "veh1"),
        strategy=rsu_protocol.STRATEGY, operation_params=rsu_protocol.format_command(3.0, 1.0, 0.0)), host.clock.t)
    assert host.plugin.command is None


def test_malformed_strings_are_counted_not_raised():
    host = metered()
    host.router.handle_operation(carma_msgs.MobilityOperation(
        m_header=host.header(host.plugin.plan_id, "veh1"), strategy=rsu_protocol.STRATEGY,
        operation_params="COMMAND|SPEED:fast,ACCEL:1.00,STEERING_ANGLE:0.00"), host.clock.t)
    assert host.plugin.command is None and host.plugin.counts["bad_messages"] == 1


def test_params_are_validated():
    with pytest.raises(PluginError, match="stale_command_s"):
        Host(stale_command_s=-1.0)


def test_every_string_reads_back_as_written():
    assert rsu_protocol.parse_info(rsu_protocol.format_info(5.0, 220.0, 230.0)) == rsu_protocol.Info(5.0, 220.0, 230.0)
    assert rsu_protocol.parse_command(rsu_protocol.format_command(2.2, 1.5, 0.0)) == rsu_protocol.Command(2.2, 1.5, 0.0)
    assert rsu_protocol.parse_status(rsu_protocol.format_status(1.0, -2.5, 3.25, 1)) == \
        rsu_protocol.Status(1.0, -2.5, 3.25, 1)
    assert rsu_protocol.parse_merge(rsu_protocol.format_merge(2.0, 1.3, 140.0)) == rsu_protocol.MergeRequest(2.0, 1.3, 140.0)
    with pytest.raises(rsu_protocol.MergeProtocolError, match="STATUS: LANE"):
        rsu_protocol.parse_status("STATUS|METER_DIST:1.00,MERGE_DIST:2.00,SPEED:3.00,LANE:x")

"""The longitudinal plant (first-order lag, limits) and the robotic / human hand-over."""

import math

import pytest
from conftest import carma, human, run, state

from carma.sim.errors import InvalidValueError
from carma.sim.events import AccSwitch, BrakeTap
from carma.sim.vehicles import HumanDriverParams, VehicleDynamics
from carma.sim.world import MODE_ACCEL, MODE_DISABLED, MODE_SPEED


def _hold(world, vid, mode, seconds, speed=0.0, accel=0.0):
    out = []
    for _ in range(int(round(seconds / world.config.step_s))):
        world.set_actuator_command(vid, mode, speed, accel)
        world.step()
        out.append(state(world, vid))
    return out


@pytest.mark.parametrize("tau_s", [0.2, 0.5, 1.0])
def test_actuator_lag_matches_first_order_step_response(make_world, tau_s):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0, VehicleDynamics(actuator_lag_s=tau_s)))
    trace = _hold(w, "veh1", MODE_ACCEL, 3.0, accel=1.0)
    for k, t in enumerate(trace):
        expected = 1.0 - math.exp(-(k + 1) * 0.1 / tau_s)
        assert t.accel_mps2 == pytest.approx(expected, abs=1e-9), f"step {k}"


def test_actuator_lag_speed_integrates_the_lagged_acceleration(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0, VehicleDynamics(actuator_lag_s=0.5)))
    trace = _hold(w, "veh1", MODE_ACCEL, 5.0, accel=1.0)
    t = 5.0
    exact = 20.0 + t - 0.5 * (1.0 - math.exp(-t / 0.5))  # v(t) of the continuous model
    assert trace[-1].speed_mps == pytest.approx(exact, abs=0.01)


def test_jerk_limit_bounds_the_change_of_acceleration(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0,
                        VehicleDynamics(actuator_lag_s=0.0, jerk_limit_mps3=2.0)))
    trace = _hold(w, "veh1", MODE_ACCEL, 1.0, accel=2.0)
    assert [round(t.accel_mps2, 9) for t in trace[:3]] == [0.2, 0.4, 0.6]


@pytest.mark.parametrize("command_mps2, expected", [(5.0, 2.5), (-20.0, -7.5)])
def test_acceleration_limits(make_world, command_mps2, expected):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0, VehicleDynamics(actuator_lag_s=0.0)))
    trace = _hold(w, "veh1", MODE_ACCEL, 0.2, accel=command_mps2)
    assert trace[-1].accel_mps2 == pytest.approx(expected)


def test_speed_never_negative_and_vehicle_holds_at_rest(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 3.0, VehicleDynamics(actuator_lag_s=0.0)))
    trace = _hold(w, "veh1", MODE_ACCEL, 5.0, accel=-2.0)
    assert min(t.speed_mps for t in trace) == 0.0
    assert trace[-1].speed_mps == 0.0 and trace[-1].accel_mps2 == 0.0
    # travelled exactly the stopping distance v^2 / (2 a)
    assert trace[-1].s_m - 500.0 == pytest.approx(3.0 ** 2 / (2 * 2.0), abs=1e-6)


def test_speed_mode_converges_to_the_commanded_speed(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0))
    trace = _hold(w, "veh1", MODE_SPEED, 30.0, speed=25.0)
    assert trace[-1].speed_mps == pytest.approx(25.0, abs=0.05)
    assert max(t.accel_mps2 for t in trace) <= 2.5 + 1e-9


def test_speed_mode_respects_the_commanded_acceleration_limit(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0, VehicleDynamics(actuator_lag_s=0.0)))
    trace = _hold(w, "veh1", MODE_SPEED, 2.0, speed=10.0, accel=1.0)
    assert min(t.accel_mps2 for t in trace) == pytest.approx(-1.0)


def test_robotic_control_reported_and_released_on_disable(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0))
    trace = _hold(w, "veh1", MODE_SPEED, 1.0, speed=20.0)
    assert trace[-1].actuators_enabled
    trace = _hold(w, "veh1", MODE_DISABLED, 0.5)
    assert not trace[-1].actuators_enabled


def test_stale_commands_release_the_pedals(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 20.0, VehicleDynamics(command_timeout_s=0.5)))
    _hold(w, "veh1", MODE_SPEED, 1.0, speed=20.0)
    run(w, 0.4)
    assert state(w, "veh1").actuators_enabled
    run(w, 0.3)
    assert not state(w, "veh1").actuators_enabled


def test_human_drives_idm_when_robotic_controller_not_enabled(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 10.0,
                        driver=HumanDriverParams(desired_speed_mps=22.0)))
    run(w, 60.0)
    t = state(w, "veh1")
    assert not t.actuators_enabled
    assert t.speed_mps == pytest.approx(22.0, abs=0.5)
    assert t.throttle_pedal >= 0.0 and t.brake_pedal >= 0.0


def test_brake_tap_disengages_until_the_controller_rearms(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0))
    w.schedule(BrakeTap("veh1", 1.0))
    before = _hold(w, "veh1", MODE_SPEED, 1.0, speed=25.0)
    assert before[-1].actuators_enabled
    during = _hold(w, "veh1", MODE_SPEED, 0.3, speed=25.0)
    assert during[0].driver_override and during[0].brake_pedal > 0.0
    assert not during[-1].actuators_enabled
    later = _hold(w, "veh1", MODE_SPEED, 2.0, speed=25.0)
    assert not later[-1].actuators_enabled and not later[-1].driver_override
    _hold(w, "veh1", MODE_DISABLED, 0.1)
    rearmed = _hold(w, "veh1", MODE_SPEED, 0.2, speed=25.0)
    assert rearmed[-1].actuators_enabled
    kinds = [e.kind for e in w.drain_events()]
    assert kinds.count("driver_override") == 1


def test_acc_switch_off_prevents_engagement(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0))
    w.schedule(AccSwitch("veh1", 0.5, on=False))
    trace = _hold(w, "veh1", MODE_SPEED, 1.0, speed=25.0)
    assert trace[0].actuators_enabled and trace[0].acc_switch_on
    assert not trace[-1].actuators_enabled and not trace[-1].acc_switch_on


def test_safety_driver_overrides_on_low_time_to_collision(make_world):
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 25.0,
                        driver=HumanDriverParams(override_ttc_s=2.0, reaction_jitter_s=0.0)))
    w.add_vehicle(human("slow", 1, 560.0, 10.0, desired_mps=10.0))
    trace = _hold(w, "veh1", MODE_ACCEL, 5.0, accel=0.0)  # the robot ignores the slow car
    assert not trace[-1].actuators_enabled
    assert w.collision_count == 0


@pytest.mark.parametrize("field, value", [("actuator_lag_s", -0.1), ("max_accel_mps2", 0.0),
                                          ("length_m", -1.0), ("jerk_limit_mps3", 0.0)])
def test_invalid_dynamics_rejected(field, value):
    with pytest.raises(InvalidValueError, match=field):
        VehicleDynamics(**{field: value})


def test_a_stop_command_brakes_at_its_limit_to_standstill(make_world):
    """Speed 0 is a stop: the limit, not the proportional taper (gain * v below limit / gain),
    sets the braking to standstill, so the stop takes v^2 / (2 d), not d / (2 gain^2) more."""
    w = make_world()
    w.add_vehicle(carma("veh1", 1, 500.0, 8.0, VehicleDynamics(actuator_lag_s=0.0)))
    start = w.fleet.s_m[w.fleet.row("veh1")]
    trace = _hold(w, "veh1", MODE_SPEED, 4.0, speed=0.0, accel=4.0)
    assert trace[-1].speed_mps == 0.0
    travelled = w.fleet.s_m[w.fleet.row("veh1")] - start
    assert travelled == pytest.approx(8.0 ** 2 / (2 * 4.0), abs=0.05)  # 8 m; the taper took 10 m
    braking = [t.accel_mps2 for t in trace if t.speed_mps > 0.0]
    assert max(braking) == pytest.approx(-4.0)  # full limit down to the last moving step

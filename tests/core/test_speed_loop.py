"""What a speed command makes the vehicle's speed loop do (carma.core.vehicle)."""

from __future__ import annotations

import pytest

from carma.core.vehicle import speed_loop_accel_mps2


def test_proportional_within_the_limits() -> None:
    assert speed_loop_accel_mps2(21.0, 20.0, 2.0, 3.0, 1.0) == pytest.approx(1.0)
    assert speed_loop_accel_mps2(30.0, 20.0, 2.0, 3.0, 1.0) == pytest.approx(2.0)
    assert speed_loop_accel_mps2(10.0, 20.0, 2.0, 3.0, 1.0) == pytest.approx(-3.0)
    assert speed_loop_accel_mps2(19.0, 20.0, 2.0, 3.0, 0.5) == pytest.approx(-0.5)


def test_a_stop_brakes_at_the_limit_while_moving_and_holds_at_rest() -> None:
    assert speed_loop_accel_mps2(0.0, 0.5, 2.0, 6.0, 1.0) == pytest.approx(-6.0)  # not -0.5
    assert speed_loop_accel_mps2(0.0, 0.0, 2.0, 6.0, 1.0) == 0.0
    assert speed_loop_accel_mps2(0.0, -0.1, 2.0, 6.0, 1.0) == 0.0
    assert speed_loop_accel_mps2(0.1, 0.5, 2.0, 6.0, 1.0) == pytest.approx(-0.4)  # not a stop

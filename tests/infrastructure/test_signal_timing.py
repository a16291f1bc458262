"""Signal timing: fixed-time plan exactness, actuated min/max green, extension and gap-out."""

from __future__ import annotations

import math

import pytest

from carma.infrastructure.signal_controller.timing import (
    GREEN,
    RED,
    YELLOW,
    PhaseSpec,
    SignalTiming,
)


def _states(t: SignalTiming, now: float) -> dict[int, int]:
    t.step(now)
    return {g.group_id: g.state for g in t.predict(now)}


def test_fixed_time_plan_runs_its_cycle_and_predicts_exact_changes():
    t = SignalTiming([PhaseSpec([2], green_s=30), PhaseSpec([4], green_s=20)], "fixed_time")
    assert _states(t, 0.0) == {2: GREEN, 4: RED}
    p = {g.group_id: g for g in t.predict(0.0)}
    assert p[2].min_end_s == p[2].max_end_s == p[2].likely_end_s == 30.0
    assert p[4].min_end_s == p[4].max_end_s == 36.0  # 30 green + 4 yellow + 2 all red
    assert _states(t, 31.0) == {2: YELLOW, 4: RED}
    assert _states(t, 35.0) == {2: RED, 4: RED}
    assert _states(t, 36.0) == {2: RED, 4: GREEN}
    p = {g.group_id: g for g in t.predict(36.0)}
    assert p[2].min_end_s == 62.0 and p[4].min_end_s == 56.0
    assert _states(t, 62.0) == {2: GREEN, 4: RED}


def test_fixed_time_offset_places_the_cycle():
    t = SignalTiming([PhaseSpec([2], green_s=30), PhaseSpec([4], green_s=20)], "fixed_time", offset_s=30.0)
    # 32 s into the 62 s cycle at the start: phase 1 yellow (30..34)
    assert _states(t, 0.0) == {2: YELLOW, 4: RED}
    assert {g.group_id: g.min_end_s for g in t.predict(0.0)}[4] == pytest.approx(4.0)


def test_actuated_green_is_extended_by_detections_and_gaps_out():
    t = SignalTiming([PhaseSpec([2], min_green_s=10, max_green_s=40), PhaseSpec([4], min_green_s=10)],
                     "actuated", passage_s=3.0)
    assert _states(t, 0.0)[2] == GREEN
    assert {g.group_id: g for g in t.predict(0.0)}[2].max_end_s == 40.0
    t.detect(2, 9.0, eta_s=5.0)  # arrives at 14 s: green held to 17 s
    g2 = {g.group_id: g for g in t.predict(9.0)}[2]
    assert g2.min_end_s == pytest.approx(17.0)
    assert _states(t, 16.9)[2] == GREEN
    assert _states(t, 17.0)[2] == YELLOW
    # the minimum end a SPAT announced is never cut short, the maximum never exceeded
    t2 = SignalTiming([PhaseSpec([2], min_green_s=10, max_green_s=20), PhaseSpec([4])], "actuated")
    for k in range(300):
        now = k * 0.1
        t2.detect(2, now, eta_s=8.0)
        if _states(t2, now)[2] != GREEN:
            assert now == pytest.approx(20.0)
            break
    else:
        pytest.fail("max green never ended the phase")


def test_actuated_serves_a_called_phase_without_recall_and_skips_one_without_call():
    t = SignalTiming([PhaseSpec([2], min_green_s=5, max_green_s=10), PhaseSpec([4], min_green_s=5, recall=False),
                      PhaseSpec([6], min_green_s=5)], "actuated")
    assert _states(t, 5.0)[2] == YELLOW
    assert _states(t, 11.0) == {2: RED, 4: RED, 6: GREEN}  # 4 had no call: skipped
    t.detect(4, 12.0)  # a call while red: served in its turn, after phase 2's
    assert _states(t, 22.0) == {2: GREEN, 4: RED, 6: RED}
    assert _states(t, 33.0) == {2: RED, 4: GREEN, 6: RED}


def test_bad_plans_are_refused():
    with pytest.raises(ValueError, match="two phases"):
        SignalTiming([PhaseSpec([2]), PhaseSpec([2, 4])])
    with pytest.raises(ValueError, match="max_green_s"):
        PhaseSpec([2], min_green_s=20, max_green_s=10)
    with pytest.raises(ValueError, match="mode"):
        SignalTiming([PhaseSpec([2])], "adaptive")
    assert math.isinf(SignalTiming([PhaseSpec([2], min_green_s=5)], "actuated").predict(100.0)[0].max_end_s)


def test_a_phase_without_detectors_lasts_its_minimum_and_is_predicted_exactly():
    t = SignalTiming([PhaseSpec([2], min_green_s=10, max_green_s=40), PhaseSpec([4], min_green_s=10, max_green_s=30)],
                     "actuated", detected_groups={2})
    assert _states(t, 10.0)[2] == YELLOW  # no detection: gap-out at the minimum
    _states(t, 16.0)
    g2 = {g.group_id: g for g in t.predict(16.0)}[2]
    assert g2.state == RED and g2.min_end_s == g2.max_end_s == pytest.approx(32.0)  # 16 + 10 + 4 + 2
    assert _states(t, 26.0)[4] == YELLOW
